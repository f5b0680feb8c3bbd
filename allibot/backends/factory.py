"""Build the backend a composed config names: the one way every caller gets one."""

from __future__ import annotations

from allibot.backends.base import Backend
from allibot.backends.config import (
    BackendConfig,
    MujocoBackendConfig,
    PybulletBackendConfig,
    RobotBackendConfig,
    TerrainConfig,
)
from allibot.robot.geometry import RobotGeometry


def backend_from_config(
    config: BackendConfig, geometry: RobotGeometry, terrain: TerrainConfig, slope_deg: float, control_hz: float
) -> Backend:
    """The backend ``config`` names by its class, for ``terrain`` at ``slope_deg`` (a simulator's; the
    robot is on its floor) and a command every ``1 / control_hz`` s. Engines are imported only when chosen."""
    control_period_s = 1.0 / control_hz
    if isinstance(config, RobotBackendConfig):
        from allibot.backends.robot_backend import RobotBackend

        return RobotBackend(config, geometry, control_period_s)
    if isinstance(config, MujocoBackendConfig):
        from allibot.backends.mujoco_backend import MujocoBackend

        return MujocoBackend(config, geometry, terrain, slope_deg, control_period_s)
    if isinstance(config, PybulletBackendConfig):
        from allibot.backends.pybullet_backend import PybulletBackend

        return PybulletBackend(config, geometry, terrain, slope_deg, control_period_s)
    raise TypeError(f"no backend is built from {type(config).__name__}")
