"""``result.json``, typed: the record every run writes (docs/results.md is its contract).

One dataclass per thing the file holds (a measured point, a trial, the baseline, the
best, an optimization, an evaluation), enums for the statuses, and one serializer and
loader (``allibot.record.codec``, driven by the dataclasses). A trial, the baseline, a
confirmation and an evaluation each hold their measured point, whose keys the JSON writes
beside their own. Every reader and writer goes through these; the JSON keys and what a
missing key reads as are docs/results.md's, which users, scripts and the report rely on.
Writes are crash-safe: temporary file, fsync, rename.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field, fields, replace
from enum import StrEnum
from pathlib import Path
from typing import Any, ClassVar

from allibot.core.interfaces import EpisodeStatus
from allibot.record.codec import decode, encode, flattened, omitted_when_null

RESULT_FILE = "result.json"
# The generators a trial may name (Trial.generator); the optimizer's nodes carry these names.
SOBOL_GENERATOR, GP_GENERATOR = "Sobol", "GP"
FAILED_SPEED_CM_S = 0.0  # what the GP is told of a GP point whose runs kept failing
CONFIG_FILE = "config.yaml"  # the run's own resolved config, what resume runs with
LOG_FILE = "allibot.log"  # the run's log: tracebacks and library chatter, beside the record
BEST_VIDEO, BASELINE_VIDEO = "best.mp4", "baseline.mp4"  # the recommended gait's and the baseline's videos
MULTIRUN_FILE = "multirun.yaml"  # Hydra writes the sweep's own config there, atop a sweep directory


class TrialStatus(StrEnum):
    RUNNING = "running"  # written before the first run starts
    COMPLETED = "completed"
    FAILED = "failed"  # every run failed: spends an evaluation, no speed
    ABANDONED = "abandoned"  # interrupted (Ctrl-C, kill, error): never measured, replaced


# A point with one of these statuses is finished: measured, and a trial so ended spent one of K_E.
FINISHED = (TrialStatus.COMPLETED, TrialStatus.FAILED)


class RunStatus(StrEnum):
    RUNNING = "running"
    COMPLETED = "completed"
    INTERRUPTED = "interrupted"  # Ctrl-C
    FAILED = "failed"  # stopped on an unexpected error; resumable


@dataclass
class Header:
    """The fields every result.json starts with."""

    mode: str
    backend: str
    terrain: str
    slope_deg: float
    gait: str
    seed: int


@dataclass(kw_only=True)
class EnergyMeasurement:
    """What the servos spent in each run of a point (one entry per run, in run order, null where not
    measured) and its means; a record without these keys loads with empty lists and null means."""

    robot_mass_kg: float | None = None  # m in the cost of transport: the configured robot's total mass
    displacements_m: list[float | None] = field(default_factory=list)  # along the course, x_o → the end
    mechanical_work_j: list[float | None] = field(default_factory=list)  # Σ positive servo power × dt
    electrical_energy_j: list[float | None] = field(default_factory=list)  # the servo model at its supply
    costs_of_transport: list[float | None] = field(default_factory=list)  # electrical / (m g displacement)
    # Each null unless every run has its value (as the mean speed: a point is judged on all its runs).
    mean_mechanical_work_j: float | None = None
    mean_electrical_energy_j: float | None = None
    mean_cost_of_transport: float | None = None
    energy_note: str = ""  # why energy is missing, when the backend could not measure it


@dataclass
class PointSummary(EnergyMeasurement):
    """The runs of one parameter point, as measured; before its first run, only the point."""

    params: dict[str, float]
    speeds_cm_s: list[float | None] = field(default_factory=list)
    mean_speed_cm_s: float | None = None
    sem_cm_s: float | None = None
    travel_times_s: list[float] = field(default_factory=list)
    episode_statuses: list[str] = field(default_factory=list)
    # Why runs ended short of the goal; for an abandoned trial, why it was cut.
    reason: str = ""
    retried_reasons: list[str] = field(default_factory=list)  # failed runs that were run again
    seconds: float | None = None  # wall time spent measuring the point, retries included (its cost)

    @property
    def reached(self) -> int:
        """How many of the runs reached the goal."""
        return self.episode_statuses.count(EpisodeStatus.REACHED)

    @property
    def runs(self) -> int:
        return len(self.episode_statuses)


@dataclass(kw_only=True)
class Trial:
    """One point the optimizer chose. Until it is measured, ``measurement`` holds only the tuned
    parameters asked for; once measured, the full set and its runs."""

    measurement: PointSummary = flattened()
    index: int = -1  # the Ax trial index; also names the trial's trajectory file
    status: TrialStatus = TrialStatus.RUNNING
    generator: str = ""  # Sobol | GP | Random
    mlflow_run_id: str | None = None
    # optimizer.context=slope: the slope this trial ran at (chosen by the schedule, not by Ax);
    # left out of the JSON without a context.
    slope_deg: float | None = omitted_when_null()
    # A trial at a point already measured (docs/optimizer.md, "A point already measured"): the index
    # of the first trial there (0: the baseline); left out of the JSON otherwise.
    repeat_of: int | None = omitted_when_null()


@dataclass(kw_only=True)
class Baseline:
    """The hand-tuned ``gait.params``, measured before the trials."""

    ALSO_WRITTEN: ClassVar[tuple[str, ...]] = ("speed_cm_s",)

    measurement: PointSummary = flattened()
    status: TrialStatus = TrialStatus.COMPLETED
    mlflow_run_id: str | None = None

    @property
    def speed_cm_s(self) -> float | None:
        """The contract's name for the baseline's mean speed."""
        return self.measurement.mean_speed_cm_s


@dataclass
class Best:
    """The best observed point: the highest mean among the trials whose runs reached the goal
    most often (every run first, then some, then none)."""

    index: int
    params: dict[str, float]
    speed_cm_s: float
    sem_cm_s: float | None
    reached: int = 0  # runs of that point that reached the goal
    runs: int = 0


@dataclass
class ModelBest:
    """The sampled point the surrogate believes best (MATLAB's ``XAtMinEstimatedObjective``):
    less fooled by one lucky noisy mean than ``best``."""

    index: int
    params: dict[str, float]
    predicted_speed_cm_s: float | None
    predicted_sem_cm_s: float | None


@dataclass
class FrontPoint:
    """A sampled point on the Pareto front of speed and cost of transport: the model's prediction
    there, and what its runs measured."""

    index: int  # the trial's index; 0 is the baseline
    params: dict[str, float]  # the tuned parameters
    predicted_speed_cm_s: float | None
    predicted_speed_sem_cm_s: float | None
    predicted_cost_of_transport: float | None
    predicted_cost_of_transport_sem: float | None
    mean_speed_cm_s: float | None  # measured, as the point's record says
    mean_cost_of_transport: float | None


@dataclass
class ParetoFront:
    """``optimizer.objectives=[speed, cost_of_transport]``: the sampled points no other sampled point
    beats on both, as the GP refitted on every trial predicts them (Ax's ``get_pareto_frontier``),
    fastest first."""

    points: list[FrontPoint] = field(default_factory=list)
    min_speed_cm_s: float | None = None  # the bounds the front was searched within (optimizer.*), if any
    max_cost_of_transport: float | None = None

    def extent(self) -> dict[str, float]:
        """Its size and, with points, the range of the predicted speeds and costs of transport."""
        speeds = [p.predicted_speed_cm_s for p in self.points if p.predicted_speed_cm_s is not None]
        costs = [p.predicted_cost_of_transport for p in self.points if p.predicted_cost_of_transport is not None]
        extent = {"front_points": float(len(self.points))}
        if speeds and costs:
            extent |= {
                "front_min_speed_cm_s": min(speeds),
                "front_max_speed_cm_s": max(speeds),
                "front_min_cost_of_transport": min(costs),
                "front_max_cost_of_transport": max(costs),
            }
        return extent


@dataclass(kw_only=True)
class Confirmation:
    """Fresh runs at the recommended point (``best_model``, else ``best``; with two objectives the
    front's fastest point) after the budget. Until they are run, ``measurement`` holds only the
    point's parameters."""

    measurement: PointSummary = flattened()
    status: TrialStatus = TrialStatus.RUNNING
    source: str = "best_model"  # best_model | best | front
    mlflow_run_id: str | None = None


@dataclass
class ContextRecommendation:
    """A contextual run's gait for one slope: the maximiser of the refitted GP's posterior mean with
    the slope fixed, and the fresh runs that confirm it there."""

    slope_deg: float
    params: dict[str, float]  # the tuned parameters
    predicted_speed_cm_s: float | None
    predicted_sem_cm_s: float | None
    confirmation: Confirmation | None = None  # optimizer.confirm_repeats runs at this slope; null until run


@dataclass
class ContextResult:
    """``optimizer.context``: what the one optimization across contexts observed and recommends."""

    name: str  # the context, e.g. slope
    range: list[float] = field(default_factory=list)  # [low, high]: the model's domain in the context
    schedule: list[float] = field(default_factory=list)  # the values the trials visit in turn
    # One per distinct schedule value, ascending, written once the budget is spent.
    recommendations: list[ContextRecommendation] = field(default_factory=list)

    def recommendation_at(self, value: float) -> ContextRecommendation | None:
        return next((r for r in self.recommendations if r.slope_deg == value), None)


@dataclass
class PriorSource:
    """One earlier optimization whose points inform this one (``optimizer.prior``)."""

    run_dir: str
    mlflow_run_id: str | None
    backend: str
    terrain: str
    slope_deg: float
    gait: str
    points: int  # measured points taken from it: baseline, trials, confirmation


@dataclass
class Prior:
    """What the earlier runs contributed: the GP's prior mean is their landscape times ``weight``.

    ``weight`` is fitted on this run's own points at every GP trial (1: the prior's shape at
    this robot's scale, 0: ignored, a cold start); ``weights`` holds it per trial index."""

    sources: list[PriorSource] = field(default_factory=list)
    points: int = 0
    weight: float | None = None  # at the last GP trial
    weights: dict[str, float] = field(default_factory=dict)  # trial index -> weight fitted when choosing it


@dataclass
class OptimizationResult:
    header: Header = flattened()
    status: RunStatus = RunStatus.RUNNING
    optimizer: dict[str, Any] = field(default_factory=dict)  # the resolved optimizer settings
    search_space: dict[str, list[float]] = field(default_factory=dict)
    baseline: Baseline | None = None
    baseline_mlflow_run_id: str | None = None  # set before the baseline's runs start
    best: Best | None = None
    improvement_factor: float | None = None
    improvement_note: str = ""  # says when the factor compares runs that did not all reach the goal
    trials: list[Trial] = field(default_factory=list)
    mlflow_run_id: str | None = None
    best_model: ModelBest | None = None
    confirmation: Confirmation | None = None
    prior: Prior | None = None  # optimizer.prior: the earlier runs that informed the GP
    pareto_front: ParetoFront | None = None  # two objectives: the front, once the budget is spent
    context: ContextResult | None = omitted_when_null()  # optimizer.context

    def point(self, index: int) -> PointSummary | None:
        """The measurement of Ax trial ``index``: the baseline's (0) or a trial's."""
        if index == 0:
            return self.baseline.measurement if self.baseline else None
        return next((t.measurement for t in self.trials if t.index == index), None)

    def completed_trials(self) -> list[Trial]:
        return [
            t
            for t in self.trials
            if t.status == TrialStatus.COMPLETED and t.measurement.mean_speed_cm_s is not None
        ]

    def best_so_far(self) -> list[float | None]:
        """Best completed mean speed after each trial, in trial order (None before the first); with a
        context, among the trials at the header's slope, as ``best`` is chosen."""
        best, out = None, []
        for t in self.trials:
            here = t.slope_deg is None or t.slope_deg == self.header.slope_deg
            speed = t.measurement.mean_speed_cm_s
            if here and t.status == TrialStatus.COMPLETED and speed is not None:
                best = speed if best is None else max(best, speed)
            out.append(best)
        return out


@dataclass
class RunRecommendation:
    """``evaluate.from_run``: the contextual run whose model recommended the evaluated gait at this
    slope, and what it predicted there."""

    from_run: str  # the run's directory, absolute
    predicted_speed_cm_s: float | None


# What an evaluation's record does not keep of its point: it has per-run reasons, no standard error or cost.
_NOT_EVALUATED = ("sem_cm_s", "reason", "seconds")


@dataclass(kw_only=True)
class EvaluateResult:
    header: Header = flattened()
    measurement: PointSummary = flattened(leaving_out=_NOT_EVALUATED)
    reached_goal: list[bool]
    reasons: list[str]
    recommended_by: RunRecommendation | None = flattened(default=None)

    @classmethod
    def of(
        cls,
        header: Header,
        point: PointSummary,
        reached_goal: list[bool],
        reasons: list[str],
        recommended_by: RunRecommendation | None = None,
    ) -> EvaluateResult:
        """The evaluation of ``point``, holding only what its record keeps: it equals the record
        loaded back."""
        unkept = {f.name: f.default for f in fields(PointSummary) if f.name in _NOT_EVALUATED}
        return cls(
            header=header,
            measurement=replace(point, **unkept),
            reached_goal=reached_goal,
            reasons=reasons,
            recommended_by=recommended_by,
        )


def reached_fraction(point: PointSummary | Best) -> float | None:
    """Runs that reached the goal / runs; None without runs."""
    return point.reached / point.runs if point.runs else None


Result = OptimizationResult | EvaluateResult
_LEGACY_KEYS = {"statuses": "episode_statuses"}  # another spelling an evaluate record may use (docs/results.md)


def to_json(result: Result) -> dict[str, Any]:
    return encode(result)


def from_json(data: dict[str, Any]) -> Result:
    """The record a ``result.json`` object holds, by its ``mode``."""
    data = {_LEGACY_KEYS.get(k, k): v for k, v in data.items()}
    return decode(EvaluateResult if data.get("mode") == "evaluate" else OptimizationResult, data)


def save_result(path: Path, result: Result) -> None:
    write_json_atomic(path, to_json(result))


def load_result(path: Path) -> Result:
    return from_json(json.loads(Path(path).read_text()))


def read_mode(run_dir: Path) -> str | None:
    """The ``mode`` of the record in ``run_dir``, or None when there is no readable record."""
    try:
        return json.loads((Path(run_dir) / RESULT_FILE).read_text()).get("mode")
    except (OSError, ValueError, AttributeError):
        return None


def write_json_atomic(path: Path, payload: Any) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(payload, f, indent=2, allow_nan=False)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
