"""Compose the experiment config outside ``@hydra.main`` (pre-flight checks, resume, tests, tools),
and turn a composed ``DictConfig`` into the typed ``AllibotConfig`` the components are given."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from functools import reduce
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, ListConfig, OmegaConf

from allibot.config.schema import AllibotConfig, register_configs
from allibot.core.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
GAIT_PARAMS = "gait.params."  # where a calibration may fit a gait parameter
GROUPS = ("robot", "terrain", "gait", "backend", "optimizer")  # the groups whose option a saved config names


def compose_config(overrides: list[str] | None = None) -> DictConfig:
    register_configs()
    if GlobalHydra.instance().is_initialized():  # inside the running app: compose on its search path
        return compose(config_name="config", overrides=list(overrides or []))
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="allibot"):
        return compose(config_name="config", overrides=list(overrides or []))


def typed(cfg: DictConfig) -> AllibotConfig:
    """The composed config as its dataclass tree, interpolations resolved (``gait.pattern`` and
    ``optimizer.prior`` as plain containers)."""
    return OmegaConf.to_object(cfg)


def load_config(overrides: list[str] | None = None) -> AllibotConfig:
    """``compose_config``, typed."""
    return typed(compose_config(overrides))


def config_yaml(cfg: AllibotConfig) -> str:
    """What a run saves as its ``config.yaml`` (``load_saved_config`` reads it back)."""
    return OmegaConf.to_yaml(OmegaConf.structured(cfg))


def _child(node: Any, name: str) -> Any:
    return node[name] if isinstance(node, Mapping) else getattr(node, name)


def value_at(cfg: AllibotConfig, key: str) -> Any:
    """The value at a dotted key (``robot.leg.foot_grip``, or ``gait.params.A_H`` in a mapping)."""
    return reduce(_child, key.split("."), cfg)


def has_key(cfg: AllibotConfig, key: str) -> bool:
    """Whether the dotted ``key`` is there (``gait.params.A_H`` is not in a gait without A_H)."""
    try:
        value_at(cfg, key)
    except (AttributeError, KeyError, TypeError):
        return False
    return True


def with_value(node: Any, key: str, value: Any) -> Any:
    """A copy of the dataclass (or mapping) ``node`` with the dotted ``key`` below it set to
    ``value``; the sections on the way are copied, the others shared."""
    head, _, rest = key.partition(".")
    new = with_value(_child(node, head), rest, value) if rest else value
    if isinstance(node, Mapping):
        return {**node, head: new}
    return dataclasses.replace(node, **{head: new})


def load_saved_config(path: Path) -> AllibotConfig:
    """A run's saved ``config.yaml``, typed."""
    return typed(compose_saved(path))


def compose_saved(path: Path) -> DictConfig:
    """A run's saved ``config.yaml``, typed again: composed with the group options it names, its values on top.

    The saved file is plain YAML; the run needs the typed schema behind every group. Saved
    keys the schema does not declare are dropped, so the run resumes on the schema in use.
    """
    saved = OmegaConf.load(path)
    choices = [f"{g}={saved[g].name}" for g in GROUPS if g in saved and "name" in saved[g]]
    typed = compose_config(choices)
    _merge_known(typed, saved)
    return typed


def _merge_known(typed: DictConfig, saved: DictConfig) -> None:
    for key, value in saved.items():
        if key not in typed:
            continue
        node = typed[key]
        if isinstance(value, DictConfig) and isinstance(node, DictConfig) and OmegaConf.get_type(node) is not dict:
            _merge_known(node, value)  # a dataclass: field by field
        elif isinstance(node, ListConfig):
            typed[key] = OmegaConf.merge(node, value)  # the saved list, its items typed (robot.links)
        else:
            typed[key] = value  # a value, or a free-form mapping replaced whole (gait.search_space)


def apply_calibration(cfg: DictConfig) -> list[str]:
    """``calibration=<calibrated.yaml>``: the keys ``mode=calibrate`` fitted, set on the config;
    returns the gait parameters of the file that this run's gait does not have, which are not
    applied (a hip amplitude fitted on the trot, in a swimming run), as a fit lets such rows ride along.

    The file maps full config keys to values (``robot.leg.foot_grip: 0.62``). Its values
    win over the same keys given on the command line: a calibration is a whole, and a key
    changed by hand belongs in the file (docs/calibration.md)."""
    if cfg.calibration is None:
        return []
    path, not_applied = Path(cfg.calibration), []
    for key, value in read_calibration(path).items():
        name = str(key).removeprefix(GAIT_PARAMS)
        if str(key).startswith(GAIT_PARAMS) and name not in cfg.gait.params:
            not_applied.append(str(key))
            continue
        current = OmegaConf.select(cfg, str(key), default=None)
        if not isinstance(current, int | float) or isinstance(current, bool):
            raise ConfigError(f"calibration: '{key}' in {path} is not a numeric config key")
        OmegaConf.update(cfg, str(key), float(value), merge=False)
    return not_applied


def read_calibration(path: Path) -> dict:
    """A calibrated.yaml's keys and values (``ConfigError``, one line, when it is not one)."""
    if not path.is_file():
        raise ConfigError(f"calibration: no file '{path}'; give a calibrated.yaml written by mode=calibrate")
    try:
        values = OmegaConf.to_container(OmegaConf.load(path))
    except Exception as exc:
        raise ConfigError(f"calibration: '{path}' is not YAML ({type(exc).__name__})") from None
    if not isinstance(values, dict):
        raise ConfigError(f"calibration: '{path}' must map config keys to values, e.g. robot.leg.foot_grip: 0.6")
    return values
