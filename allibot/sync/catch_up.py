"""Push to MLflow what it misses of finished optimizations: ``python -m allibot.sync <run dir | sweep dir>``.

``result.json`` is the record and MLflow its mirror. After a tracking outage that outlived
the run, or to copy records into another store (``--tracking-uri``), this creates the
runs the store lacks and closes the ones left open. It writes each new run's id into the
record, so running it twice creates nothing twice. A running optimization catches up by
itself: sync it once it has stopped.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from allibot.core.errors import EXIT_FAILED, AllibotError, describe, exit_with
from allibot.record.results import CONFIG_FILE, MULTIRUN_FILE, RESULT_FILE, read_mode

TOOL = "sync"


def run_dirs(folder: Path) -> list[Path]:
    """The optimizations in ``folder``: itself when it holds a record, else its sub-folders that do."""
    if (folder / RESULT_FILE).exists():
        return [folder]
    return sorted((p.parent for p in folder.glob(f"*/{RESULT_FILE}")), key=lambda p: p.name)


def sync_run(run_dir: Path, tracking_uri: str | None) -> str:
    """One optimization mirrored; returns the line that says what was done."""
    from allibot.config.compose import load_saved_config
    from allibot.optim.record import RunRecord
    from allibot.optim.settings import parent_run
    from allibot.tracking.mirror import RecordMirror
    from allibot.tracking.mlflow_tracker import MlflowTracker
    from allibot.tracking.store import resolve_uri

    cfg = load_saved_config(run_dir / CONFIG_FILE)
    tracker = MlflowTracker(tracking_uri or resolve_uri(cfg.tracking.uri), cfg.tracking.experiment)
    record = RunRecord.load(run_dir)
    sweep = str(run_dir.parent) if (run_dir.parent / MULTIRUN_FILE).exists() else None
    mirror = RecordMirror(tracker, record.result, record.save, parent_run(cfg), cfg.gait.params, run_dir, sweep)
    # A record left running (a killed process) may be resumed: leave its open runs to the resume.
    report = mirror.sync(live=record.result.status == "running")
    return f"{run_dir}: {report}; MLflow run {record.result.mlflow_run_id} in {tracker.uri}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m allibot.sync", description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a run directory, or a sweep directory of them")
    parser.add_argument(
        "--tracking-uri", default=None, help="MLflow store (default: the one each run's config.yaml names)"
    )
    args = parser.parse_args(argv)
    folder = args.folder.resolve()
    if not folder.is_dir():
        exit_with(TOOL, f"folder: '{args.folder}' is not a directory; allowed: a run or sweep directory")
    found = [d for d in run_dirs(folder) if read_mode(d) == "optimize"]
    if not found:
        exit_with(TOOL, f"folder: no optimization ({RESULT_FILE} of mode optimize) in '{args.folder}'")
    for run_dir in found:
        try:
            print(sync_run(run_dir, args.tracking_uri))
        except AllibotError as exc:  # a tracking URI that cannot be used, a bad saved config
            exit_with(TOOL, str(exc))
        except Exception as exc:  # the store failed midway: what was pushed is kept in the record
            exit_with(TOOL, f"{run_dir}: {describe(exc)}; run it again, it creates nothing twice", EXIT_FAILED)
