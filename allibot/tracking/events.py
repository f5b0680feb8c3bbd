"""What an optimization tells its subscribers: a point started, a run of it ended, the point
finished, the run finished or stopped.

MLflow, the live page, the trajectory files, the figures and the terminal lines each
subscribe (``RunListener``) and none knows the others exist. ``Listeners`` calls them in the
order they were given; every event reaches a subscriber after the record holds what it says.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import ClassVar, Protocol

import numpy as np

from allibot.core.interfaces import Observation
from allibot.record.results import Baseline, Confirmation, OptimizationResult, RunStatus, Trial


class Kind(StrEnum):
    BASELINE = "baseline"
    TRIAL = "trial"
    CONFIRMATION = "confirmation"


@dataclass(frozen=True)
class Point:
    """A point to measure: ``repeats`` runs of ``tuned`` (over the gait's own parameters), seeded by
    ``seed_point``, at ``slope_deg`` (None: the run's own slope)."""

    kind: Kind
    tuned: dict[str, float]
    repeats: int
    seed_point: int  # a trial's is its Ax index
    slope_deg: float | None = None
    number: int = 0  # a trial: its evaluation, 1 to K_E
    generator: str = ""  # a trial: the node that chose it (Sobol, GP ...)
    prior_weight: float | None = None  # a GP trial with a prior: the weight the GP gave the prior
    source: str = ""  # a confirmation: what recommended it (best_model, best, front, context)


Entry = Baseline | Trial | Confirmation


@dataclass(frozen=True)
class PointStarted:
    """Before the point's runs. ``entry``: its record entry, which takes the MLflow run's id; None for
    the baseline, recorded once measured (its run's id goes to ``result.baseline_mlflow_run_id``)."""

    point: Point
    entry: Trial | Confirmation | None
    result: OptimizationResult


@dataclass(frozen=True)
class EpisodeFinished:
    point: Point
    run: int  # from 0
    speed_cm_s: float | None  # None: the run failed, for ``reason``
    reason: str


@dataclass(frozen=True)
class PointFinished:
    """After the record holds the point's measurement (``entry``)."""

    point: Point
    entry: Entry
    trajectories: list[np.ndarray]  # one per run: rows of (time, x, y, ...)
    result: OptimizationResult


@dataclass(frozen=True)
class RunStarted:
    """``abandoned``, ``dropped`` (resumed): the trials a crash left running, now abandoned, and the
    confirmations it left running, now taken out of the record to be run again."""

    result: OptimizationResult
    resumed: bool
    used: int  # evaluations spent before this process
    abandoned: list[Trial] = field(default_factory=list)
    dropped: list[Confirmation] = field(default_factory=list)


@dataclass(frozen=True)
class RunStopped:
    """Ctrl-C (``INTERRUPTED``) or an unexpected error (``FAILED``, ``error`` its one line); the record is
    saved with the running trial abandoned for ``reason``."""

    status: RunStatus
    reason: str
    used: int
    error: str | None = None


class RunListener(Protocol):
    """A subscriber: every method does nothing unless overridden. ``follows_ticks``: ``tick`` is called
    at every camera frame or simulator step (only then: the episode loop skips the call otherwise)."""

    follows_ticks: ClassVar[bool] = False

    def run_started(self, event: RunStarted) -> None:
        return None

    def point_started(self, event: PointStarted) -> None:
        return None

    def tick(self, obs: Observation) -> None:
        return None

    def episode_finished(self, event: EpisodeFinished) -> None:
        return None

    def point_finished(self, event: PointFinished) -> None:
        return None

    def run_finished(self, result: OptimizationResult) -> None:
        return None

    def run_stopped(self, event: RunStopped) -> None:
        return None

    def close(self) -> None:
        """Release what it holds (a server, a file), whatever happened."""
        return None


class Listeners:
    """The subscribers of one run, called in order."""

    def __init__(self, listeners: Sequence[RunListener]) -> None:
        self.listeners = list(listeners)
        following = [listener for listener in self.listeners if listener.follows_ticks]

        def tick(obs: Observation) -> None:
            for listener in following:
                listener.tick(obs)

        self.on_tick: Callable[[Observation], None] | None = tick if following else None

    def run_started(self, event: RunStarted) -> None:
        for listener in self.listeners:
            listener.run_started(event)

    def point_started(self, event: PointStarted) -> None:
        for listener in self.listeners:
            listener.point_started(event)

    def episode_finished(self, event: EpisodeFinished) -> None:
        for listener in self.listeners:
            listener.episode_finished(event)

    def point_finished(self, event: PointFinished) -> None:
        for listener in self.listeners:
            listener.point_finished(event)

    def run_finished(self, result: OptimizationResult) -> None:
        for listener in self.listeners:
            listener.run_finished(result)

    def run_stopped(self, event: RunStopped, on_error: Callable[[], None]) -> None:
        """Every subscriber is told, even after one fails (the tracking server may be what failed);
        ``on_error`` runs inside the handler of each failure."""
        for listener in self.listeners:
            try:
                listener.run_stopped(event)
            except Exception:
                on_error()

    def close(self) -> None:
        for listener in self.listeners:
            listener.close()
