"""Command line: ``python -m allibot [overrides]`` (also the ``allibot`` script).

The command line is checked (``preflight``) before Hydra creates a run directory, so a
bad value costs one line and nothing else.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from allibot.config.compose import CONF_DIR
from allibot.config.preflight import preflight
from allibot.config.schema import register_configs
from allibot.config.validate import validate, warnings_for
from allibot.errors import EXIT_INTERRUPTED, EXIT_USAGE, BackendFault, ConfigError, TrackingError

register_configs()  # also where a launcher unpickles the task in another process (Ray)


def fail(message: str) -> None:
    print(f"allibot: error: {message}", file=sys.stderr)
    sys.exit(EXIT_USAGE)


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def run(cfg: DictConfig) -> float | None:
    try:
        validate(cfg)
    except ConfigError as exc:
        fail(str(exc))
    for warning in warnings_for(cfg):
        print(f"allibot: warning: {warning}", file=sys.stderr)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        return dispatch(cfg, run_dir)
    except (BackendFault, TrackingError, ConfigError) as exc:  # the robot, its camera, the store, a value
        fail(str(exc))
    return None


def dispatch(cfg: DictConfig, run_dir: Path) -> float | None:
    if cfg.mode == "evaluate":
        from allibot.evaluate import run_evaluate

        try:
            return run_evaluate(cfg, run_dir)["mean_speed_cm_s"]
        except KeyboardInterrupt:
            print("allibot: interrupted: the robot was stopped; no result written", file=sys.stderr)
            sys.exit(EXIT_INTERRUPTED)
    from allibot.optim.run import run_optimize

    hydra_cfg = HydraConfig.get()
    sweep = hydra_cfg.sweep.dir if hydra_cfg.mode == RunMode.MULTIRUN else None
    best = run_optimize(cfg, run_dir, sweep=sweep)["best"]
    return best["speed_cm_s"] if best else None


def main() -> None:
    register_configs()
    try:
        preflight(sys.argv[1:])
    except ConfigError as exc:
        fail(str(exc))
    run()


if __name__ == "__main__":
    main()
