"""Build the backend a composed config names: the one way every caller gets one."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from allibot.backends.base import Backend
from allibot.backends.config import MujocoBackendConfig, PybulletBackendConfig, RobotBackendConfig
from allibot.robot.geometry import RobotGeometry


def backend_from_config(cfg: DictConfig, geometry: RobotGeometry) -> Backend:
    """The backend of ``cfg.backend``, chosen by its config class, for ``cfg.terrain``, ``cfg.slope``
    and a command every ``1 / cfg.task.control_hz`` s. Engines are imported only when chosen."""
    config = OmegaConf.to_object(cfg.backend)
    control_period_s = 1.0 / cfg.task.control_hz
    if isinstance(config, RobotBackendConfig):
        from allibot.backends.robot_backend import RobotBackend

        return RobotBackend(config, geometry, control_period_s)
    terrain = OmegaConf.to_object(cfg.terrain)
    slope_deg = float(cfg.slope)
    if isinstance(config, MujocoBackendConfig):
        from allibot.backends.mujoco_backend import MujocoBackend

        return MujocoBackend(config, geometry, terrain, slope_deg, control_period_s)
    if isinstance(config, PybulletBackendConfig):
        from allibot.backends.pybullet_backend import PybulletBackend

        return PybulletBackend(config, geometry, terrain, slope_deg, control_period_s)
    raise TypeError(f"no backend is built from {type(config).__name__}")
