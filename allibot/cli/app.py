"""Command line: ``python -m allibot [overrides]`` (also the ``allibot`` script).

The command line is checked (``preflight``) before Hydra creates a run directory, so a
bad value costs one line and nothing else.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import NoReturn

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from allibot.config.compose import CONF_DIR, apply_calibration, read_calibration, typed, why_not_applied
from allibot.config.help import app_help, wants_help
from allibot.config.hydra_private import read_the_mode_from_the_command_line
from allibot.config.preflight import is_multirun, preflight
from allibot.config.schema import AllibotConfig, Mode, register_configs
from allibot.config.validate import validate, warnings_for
from allibot.core.errors import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    BackendFault,
    ConfigError,
    TrackingError,
    append_traceback,
    describe,
    exit_with,
)
from allibot.core.fast_exit import exit_now
from allibot.optim.priors import prior_of
from allibot.record.results import LOG_FILE

register_configs()  # also where a launcher unpickles the task in another process (Ray)


def fail(message: str) -> NoReturn:
    exit_with("allibot", message)


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def run(cfg: DictConfig) -> float | None:
    try:
        not_applied = apply_calibration(cfg)
        validate(cfg)
    except ConfigError as exc:
        fail(str(exc))
    for key in not_applied:
        print(f"allibot: warning: calibration: {why_not_applied(cfg, key)}", file=sys.stderr)
    for warning in warnings_for(cfg):
        print(f"allibot: warning: {warning}", file=sys.stderr)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    config = typed(cfg)  # below here every component is given its typed sections
    try:
        return dispatch(config, run_dir)
    except (BackendFault, TrackingError, ConfigError) as exc:  # the robot, its camera, the store, a value
        fail(str(exc))
    except Exception as exc:  # a defect: one line here, the traceback in the run's log
        append_traceback(run_dir / LOG_FILE)
        print(f"allibot: error: {describe(exc)} (traceback in {run_dir / LOG_FILE})", file=sys.stderr)
        sys.exit(EXIT_FAILED)
    return None


def dispatch(cfg: AllibotConfig, run_dir: Path) -> float | None:
    from allibot.core.cores import limit_torch_threads

    limit_torch_threads()  # before Ax brings torch in: the GP fits are small (allibot/core/cores.py)
    if cfg.mode == Mode.evaluate:
        from allibot.cli.evaluate import run_evaluate

        try:
            return run_evaluate(cfg, run_dir).measurement.mean_speed_cm_s
        except KeyboardInterrupt:
            print("allibot: interrupted: the robot was stopped; no result written", file=sys.stderr)
            sys.exit(EXIT_INTERRUPTED)
    if cfg.mode == Mode.calibrate:
        from allibot.sim2real.calibration import run_calibrate

        return run_calibrate(cfg, run_dir)["after"]["msle"]
    from allibot.optim.run import run_optimize

    hydra_cfg = HydraConfig.get()
    # resolved: the report compares its --sweep folder, resolved, with this tag
    sweep = str(Path(hydra_cfg.sweep.dir).resolve()) if hydra_cfg.mode == RunMode.MULTIRUN else None
    best = run_optimize(cfg, run_dir, sweep=sweep).best
    return best.speed_cm_s if best else None


def main() -> None:
    register_configs()
    read_the_mode_from_the_command_line()  # the config is composed once for the run, not twice
    if wants_help(sys.argv[1:]) and (page := app_help(sys.argv[1:])) is not None:
        print(page)
        exit_now(0)
    try:
        checked = preflight(sys.argv[1:])
        for cfg in checked:
            if cfg.mode == Mode.optimize and cfg.resume is None:
                prior_of(
                    cfg.optimizer, cfg.gait, cfg.tracking.uri
                )  # a prior that cannot be used is refused before any run starts
        if not is_multirun(sys.argv[1:]):  # a sweep's callback checks before its first job
            check_tracking(checked)
    except (ConfigError, TrackingError) as exc:
        fail(str(exc))
    sys.argv += resume_in_place(sys.argv[1:]) + calibration_shown(sys.argv[1:], checked)
    try:
        run()
    except SystemExit as exc:
        exit_now(exc.code)
    exit_now(0)


def check_tracking(checked: list[AllibotConfig]) -> None:
    """Raise ``TrackingError`` (one line) when a tracking server a run would log to does not answer
    or refuses its credentials: before Hydra makes the run directory, so nothing has started."""
    from allibot.tracking.store import check_server, resolve_uri

    for uri in dict.fromkeys(resolve_uri(c.tracking.uri) for c in checked if c.mode != Mode.evaluate):
        check_server(uri)


def calibration_shown(args: list[str], checked: list[AllibotConfig]) -> list[str]:
    """``--cfg job calibration=<file>``: the file's values as overrides, so that the config Hydra
    prints is the one a run gets (a run applies the file after Hydra composes; its values win)."""
    if not any(a in ("--cfg", "-c") for a in args) or len({c.calibration for c in checked}) != 1:
        return []
    path = checked[0].calibration
    if path is None:
        return []
    return [f"{key}={float(value)!r}" for key, value in read_calibration(Path(path)).items()]


def resume_in_place(args: list[str]) -> list[str]:
    """A resumed run logs into its own folder (``allibot.log``), without a new, empty run dir
    and without overwriting the ``.hydra/`` record of the command that started it."""
    resume = next((a.split("=", 1)[1] for a in args if a.startswith("resume=")), None)
    if resume in (None, "null") or any(a.startswith("hydra.run.dir=") for a in args):
        return []
    return [f"hydra.run.dir={Path(resume).resolve()}", "hydra.output_subdir=null"]


if __name__ == "__main__":
    main()
