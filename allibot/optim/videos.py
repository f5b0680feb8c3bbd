"""The optimization's videos: the confirmed gait (``best.mp4``) and the baseline (``baseline.mp4``).

Made once the summary line is out, so the run's own time and its record are what they were without
them: each is its point's first run again, on an engine of its own, with its seed, and is written
only if its speed is the record's (``allibot.render.recording``). They sit in the run directory
beside ``result.json`` and are artifacts of the MLflow parent run (docs/results.md, "Videos").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from allibot.config.schema import AllibotConfig
from allibot.core.errors import EXIT_INTERRUPTED, append_traceback, describe
from allibot.core.progress import Progress, format_speed
from allibot.optim.settings import CONFIRMATION_POINT
from allibot.record.results import (
    BASELINE_VIDEO,
    BEST_VIDEO,
    LOG_FILE,
    OptimizationResult,
    PointSummary,
    TrialStatus,
)


@dataclass(frozen=True)
class Shown:
    """A video to make: ``file`` of the first run of ``point`` (the seeds' point), what it ``is``."""

    file: str
    what: str
    point: int
    measurement: PointSummary


def shown_points(result: OptimizationResult) -> list[Shown]:
    """The confirmed point (the best trial when there is no completed confirmation), then the baseline;
    a point without a first run's speed (failed) is left out."""
    shown = []
    confirmation, best = result.confirmation, result.best
    if confirmation is not None and confirmation.status == TrialStatus.COMPLETED:
        shown.append(Shown(BEST_VIDEO, "the confirmation's", CONFIRMATION_POINT, confirmation.measurement))
    elif best is not None and (measurement := result.point(best.index)) is not None:
        shown.append(Shown(BEST_VIDEO, f"trial {best.index}'s", best.index, measurement))
    if result.baseline is not None:
        shown.append(Shown(BASELINE_VIDEO, "the baseline's", 0, result.baseline.measurement))
    return [s for s in shown if s.measurement.speeds_cm_s and s.measurement.speeds_cm_s[0] is not None]


class Videos:
    """**Arguments**: ``cfg`` the run's config (``tracking.video`` turns the videos off), ``run_dir``,
    ``progress`` its lines, ``log_artifacts`` what puts files on the MLflow parent run.

    **Promise** ``make(result)``: after a completed optimization, the videos written and logged, and one
    line saying so, or why not. A failure to render is that line (the traceback in ``allibot.log``), never
    the run's failure: its record is complete. Ctrl-C stops it with ``EXIT_INTERRUPTED``."""

    def __init__(
        self, cfg: AllibotConfig, run_dir: Path, progress: Progress, log_artifacts: Callable[[list[Path]], None]
    ) -> None:
        self.cfg, self.run_dir, self.progress, self.log_artifacts = cfg, run_dir, progress, log_artifacts

    def make(self, result: OptimizationResult) -> None:
        from allibot.render.recording import videos_wanted

        if not videos_wanted(self.cfg.tracking.video):
            return
        if self.cfg.optimizer.context is not None:
            self.progress.log(
                "video: none with optimizer.context (a gait per slope); tracking.video=false skips this"
            )
            return
        try:
            self._make(result)
        except KeyboardInterrupt:
            self.progress.log("video: interrupted; the record is complete")
            raise SystemExit(EXIT_INTERRUPTED) from None
        except Exception as exc:  # the record is complete: a video that cannot be made is a line, not a failure
            append_traceback(self.run_dir / LOG_FILE)
            self.progress.log(f"video: not made: {describe(exc)} (traceback in {self.run_dir / LOG_FILE})")

    def _make(self, result: OptimizationResult) -> None:
        from allibot.render.recording import record_run

        written, lines = [], []
        for shown in shown_points(result):
            measurement = shown.measurement
            speed = measurement.speeds_cm_s[0]
            recording = record_run(self.cfg, measurement.params, shown.point, speed, self.run_dir / shown.file)
            if recording.path is None:
                if recording.episode is None:  # no renderer: the same for every video
                    self.progress.log(f"video: none: {recording.note}")
                    return
                lines.append(f"video: {shown.file} not written: {recording.note}, {shown.what} first run's speed")
                continue
            written.append(recording.path)
            lines.append(
                f"{shown.file} ({shown.what} first run, {format_speed(speed)}, "
                f"{recording.episode.travel_time_s:g} s)"
            )
        if written:
            self.log_artifacts(written)
        done = [line for line in lines if not line.startswith("video:")]
        if done:
            self.progress.log(f"video: wrote {' and '.join(done)} in {self.run_dir}")
        for line in lines:
            if line.startswith("video:"):
                self.progress.log(line)
