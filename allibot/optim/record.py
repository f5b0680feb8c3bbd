"""The optimization's bookkeeping on its typed record (``result.json``), saved after every change.

It is the source of truth for resuming: the Ax experiment is rebuilt from it, so a run
killed at any instant loses no completed trial and repeats none. A trial is written as
``running`` before it starts; a resumed run turns such a trial into ``abandoned``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from allibot.record.results import (
    FINISHED,
    RESULT_FILE,
    Baseline,
    Best,
    Confirmation,
    Header,
    OptimizationResult,
    PointSummary,
    RunStatus,
    Trial,
    TrialStatus,
    load_result,
    save_result,
)

if TYPE_CHECKING:
    from allibot.env.episode import EpisodeResult

CONTEXT_KEY = "slope_deg"  # the slope, compared as one more coordinate with a context
SAME_POINT = 1e-3  # two points closer than this fraction of every tuned range (and the slope's) are one gait


@dataclass
class RunRecord:
    """An optimization's ``result.json`` in ``run_dir`` and the only code that changes it.

    **Arguments**: ``run_dir`` (the run's Hydra output folder, or ``resume=<run dir>``) and
    ``result``, the typed record (``allibot.record.results``; the JSON's keys and units in
    docs/results.md). ``start`` begins a new record, ``load`` reads a saved one.

    **Promise**: every change that ends a step (``finish``, ``set_baseline``,
    ``set_status``) saves the file atomically, so it is never half-written; ``best`` and
    the improvement factor over the baseline are kept current, a point that reached the
    goal in every run ranking above a faster one that did not. The budget spent counts
    completed and failed trials; abandoned ones run again.
    """

    run_dir: Path
    result: OptimizationResult

    @property
    def path(self) -> Path:
        return self.run_dir / RESULT_FILE

    @classmethod
    def start(cls, run_dir: Path, header: Header, optimizer: dict[str, Any], search_space: dict) -> RunRecord:
        return cls(Path(run_dir), OptimizationResult(header, optimizer=optimizer, search_space=search_space))

    @classmethod
    def load(cls, run_dir: Path) -> RunRecord:
        result = load_result(Path(run_dir) / RESULT_FILE)
        assert isinstance(result, OptimizationResult)
        return cls(Path(run_dir), result)

    def save(self) -> None:
        save_result(self.path, self.result)

    # Trials ---------------------------------------------------------------------------
    @property
    def trials(self) -> list[Trial]:
        return self.result.trials

    def used_budget(self) -> int:
        """Evaluations spent: completed and failed trials (abandoned ones are run again)."""
        return sum(t.status in FINISHED for t in self.trials)

    def abandon_interrupted(self, reason: str) -> list[Trial]:
        """Turn trials left ``running`` by a crash into ``abandoned``; returns them."""
        left = [t for t in self.trials if t.status == TrialStatus.RUNNING]
        for trial in left:
            trial.status, trial.measurement.reason = TrialStatus.ABANDONED, reason
        return left

    def drop_running_confirmations(self) -> list[Confirmation]:
        """Take confirmations left ``running`` by a crash out of the record (they run again); returns them."""
        dropped = []
        if self.result.confirmation is not None and self.result.confirmation.status == TrialStatus.RUNNING:
            dropped.append(self.result.confirmation)
            self.result.confirmation = None
        for recommendation in self.result.context.recommendations if self.result.context else []:
            confirmation = recommendation.confirmation
            if confirmation is not None and confirmation.status == TrialStatus.RUNNING:
                dropped.append(confirmation)
                recommendation.confirmation = None
        return dropped

    def begin_trial(self, index: int, params: dict[str, float], generator: str, slope_deg: float | None) -> Trial:
        """A trial ``running`` in the record (saved by the caller, once its MLflow run is known);
        ``slope_deg``: with a context, the slope it runs at. A trial at a point already measured
        says which (``repeat_of``)."""
        trial = Trial(
            measurement=PointSummary(params=params),
            index=index,
            generator=generator,
            slope_deg=slope_deg,
            repeat_of=self.measured_index(params, slope_deg),
        )
        self.trials.append(trial)
        return trial

    def measured_index(self, params: dict[str, float], slope_deg: float | None) -> int | None:
        """The index of the first measured point (0: the baseline; completed and failed trials) at
        ``params`` and ``slope_deg``, each tuned value within ``SAME_POINT`` of its range; or None."""
        result = self.result
        ranges = {name: (float(low), float(high)) for name, (low, high) in result.search_space.items()}
        if result.context is not None and result.context.range:
            ranges[CONTEXT_KEY] = (float(result.context.range[0]), float(result.context.range[1]))

        def values(point: dict[str, float], slope: float | None) -> dict[str, float]:
            return {**{n: float(point[n]) for n in result.search_space}, CONTEXT_KEY: slope or 0.0}

        here = values(params, slope_deg)
        measured = [(0, result.baseline, result.header.slope_deg)] if result.baseline is not None else []
        measured += [(t.index, t, t.slope_deg) for t in self.trials]
        for index, entry, slope in measured:
            if entry.status not in FINISHED or not entry.measurement.runs:
                continue
            there = values(entry.measurement.params, slope if result.context is not None else None)
            if all(abs(here[n] - there[n]) <= SAME_POINT * (high - low) for n, (low, high) in ranges.items()):
                return index
        return None

    def ran(self, entry: Trial | Confirmation, episode: EpisodeResult) -> None:
        """A run of the running ``entry`` ended: a failed one is added to its ``retried_reasons``
        and saved, so that a trial abandoned later (even by a kill) still says what the robot ran.
        ``finish`` then replaces the lot with the point's summary."""
        if episode.speed_cm_s is None:
            entry.measurement.retried_reasons.append(episode.outcome)
            self.save()

    def finish(self, entry: Trial | Confirmation, point: PointSummary) -> None:
        """A trial's or confirmation's measurement: the one place a summary is copied into an entry."""
        entry.measurement = point
        entry.status = TrialStatus.COMPLETED if point.mean_speed_cm_s is not None else TrialStatus.FAILED
        self._update_best()
        self.save()

    def set_baseline(self, point: PointSummary, run_id: str | None) -> Baseline:
        status = TrialStatus.COMPLETED if point.mean_speed_cm_s is not None else TrialStatus.FAILED
        self.result.baseline = Baseline(measurement=point, status=status, mlflow_run_id=run_id)
        self._update_best()
        self.save()
        return self.result.baseline

    def set_status(self, status: RunStatus) -> None:
        self.result.status = status
        self.save()

    def _update_best(self) -> None:
        # With a context, the trials at the baseline's slope: the improvement factor compares like
        # with like (a descent is faster than the baseline's floor whatever the gait); per slope,
        # the run's recommendations say the rest.
        slope = self.result.header.slope_deg
        done = [t for t in self.result.completed_trials() if t.slope_deg is None or t.slope_deg == slope]
        if not done:
            return
        # Reaching the goal first: a fast point that times out is not better than one that arrives.
        best = max(done, key=lambda t: (reach_tier(t.measurement), t.measurement.mean_speed_cm_s))
        point = best.measurement
        self.result.best = Best(
            best.index, point.params, point.mean_speed_cm_s, point.sem_cm_s, point.reached, point.runs
        )
        baseline = self.result.baseline
        speed = baseline.speed_cm_s if baseline else None
        self.result.improvement_factor = point.mean_speed_cm_s / speed if speed else None
        self.result.improvement_note = improvement_note(baseline.measurement, point) if speed else ""


def reach_tier(point: PointSummary) -> int:
    """2: every run reached the goal; 1: some did; 0: none did."""
    return 2 if point.runs and point.reached == point.runs else (1 if point.reached else 0)


def improvement_note(baseline: PointSummary, best: PointSummary) -> str:
    """What the improvement factor compares, when it is not goal-reaching runs on both sides."""
    if baseline.reached == 0:
        return "the baseline never reached the goal: the factor compares against its progress speed"
    if reach_tier(baseline) < 2 or reach_tier(best) < 2:
        return "not every run of the baseline and the best reached the goal"
    return ""
