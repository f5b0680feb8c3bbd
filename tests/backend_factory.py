"""Build any simulation backend from the project config, the way the runner does."""

from __future__ import annotations

from omegaconf import DictConfig

from allibot.backends import Backend, backend_from_config
from allibot.config import compose_config
from allibot.robot import build_geometry

SIM_BACKENDS = ["mujoco", "pybullet"]


def make_backend(name: str, *overrides: str) -> tuple[Backend, DictConfig]:
    cfg = compose_config([f"backend={name}", *overrides])
    return backend_from_config(cfg, build_geometry(cfg.robot)), cfg
