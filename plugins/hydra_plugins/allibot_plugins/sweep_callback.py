"""Group a multirun sweep in MLflow and summarise it.

Before the first job: check that a tracking server answers (one line and exit 2 when
none does, as a single run), then create the tracking store and experiment, so that
parallel jobs do not race to create one sqlite file. Each job tags its parent run ``sweep=<sweep dir>``
(filter in the UI with ``tags.sweep = '...'``). After each job: how many are done, of how
many, and the estimated rest. After the last job: one line per job.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import sys
import time
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from hydra.utils import get_class
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


def sweep_size(multirun: DictConfig) -> int:
    """How many jobs the basic sweeper makes: the product of every swept key's values (the command
    line's, over ``hydra.sweeper.params``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = multirun.hydra.sweeper.get("params")
    by_key = {key: f"{key}={value}" for key, value in (params or {}).items()}
    by_key |= {text.split("=", 1)[0]: text for text in multirun.hydra.overrides.task}
    overrides = OverridesParser.create().parse_overrides(list(by_key.values()))
    return math.prod(len(list(o.sweep_string_iterator())) if o.is_sweep_override() else 1 for o in overrides)


def jobs_done(sweep_dir: Path) -> int:
    """Jobs whose record is no longer running (records are replaced atomically: never half-written)."""
    from allibot.record.results import RESULT_FILE

    return sum(json.loads(p.read_text()).get("status") != "running" for p in sweep_dir.glob(f"*/{RESULT_FILE}"))


def in_joblib_worker(config: DictConfig) -> bool:
    """Whether this process is a worker of the joblib launcher: a child process whose sweep's
    launcher class is ``JoblibLauncher`` or a subclass of it."""
    if multiprocessing.parent_process() is None:
        return False
    try:
        from hydra_plugins.hydra_joblib_launcher.joblib_launcher import JoblibLauncher
    except ImportError:  # the joblib plugin is not installed: no launcher is joblib's
        return False
    target = config.hydra.launcher.get("_target_")
    return target is not None and issubclass(get_class(target), JoblibLauncher)


class SweepCallback(Callback):
    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if config.get("mode") != "optimize":
            return
        from allibot.core.errors import TrackingError, describe, exit_with
        from allibot.tracking.store import (
            check_server,
            ensure_experiment,
            open_client,
            quiet_fast_client,
            resolve_uri,
        )

        uri = resolve_uri(config.tracking.uri)
        try:
            check_server(uri)  # as a single run does: one line, not MLflow's minutes of retries
            quiet_fast_client()
            ensure_experiment(open_client(uri), config.tracking.experiment, uri)
        except TrackingError as exc:
            exit_with("allibot", f"{exc}; no job of the sweep was started")
        except Exception as exc:  # MLflow raises many kinds; the user needs the first line
            exit_with("allibot", f"tracking.uri: cannot open the store '{uri}': {describe(exc)}")

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        """One progress line per finished job (in the job's own process, which a launcher may run anywhere)."""
        from allibot.core.progress import format_done, stamped
        from allibot.record.results import MULTIRUN_FILE

        if in_joblib_worker(config):
            from allibot.core.fast_exit import leave_without_teardown

            leave_without_teardown()  # the sweep ends when its workers have

        sweep_dir = Path(config.hydra.sweep.dir)
        multirun = sweep_dir / MULTIRUN_FILE
        if not multirun.exists():  # not a multirun
            return
        total = sweep_size(OmegaConf.load(multirun))
        elapsed = time.time() - multirun.stat().st_mtime
        line = stamped(
            elapsed, f"sweep {sweep_dir}: {format_done(jobs_done(sweep_dir), total, elapsed, 'jobs done')}"
        )
        print(line, file=sys.stderr, flush=True)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from allibot.core.progress import format_speed
        from allibot.record.results import RESULT_FILE, EvaluateResult, load_result

        sweep_dir = Path(config.hydra.sweep.dir)
        rows = []
        for path in sorted(sweep_dir.glob(f"*/{RESULT_FILE}"), key=lambda p: p.parent.name):
            result = load_result(path)
            overrides = path.parent / ".hydra" / "overrides.yaml"
            label = " ".join(OmegaConf.load(overrides)) if overrides.exists() else path.parent.name
            if isinstance(result, EvaluateResult):
                rows.append(f"  {label}: {format_speed(result.measurement.mean_speed_cm_s)}")
                continue
            factor = result.improvement_factor
            rows.append(
                f"  {label}: {format_speed(result.best.speed_cm_s if result.best else None)}"
                + (f", {factor:.2f}x the baseline" if factor else "")
            )
        if rows:
            log.info("sweep %s: %d job(s)\n%s", sweep_dir, len(rows), "\n".join(rows))
