"""Build any simulation backend from the project config, the way the runner does."""

from __future__ import annotations

from allibot.backends import Backend, backend_from_config
from allibot.config import load_config
from allibot.config.schema import AllibotConfig
from allibot.robot import build_geometry

SIM_BACKENDS = ["mujoco", "pybullet"]


def make_backend(name: str, *overrides: str) -> tuple[Backend, AllibotConfig]:
    cfg = load_config([f"backend={name}", *overrides])
    geometry = build_geometry(cfg.robot)
    return backend_from_config(cfg.backend, geometry, cfg.terrain, cfg.slope, cfg.task.control_hz), cfg
