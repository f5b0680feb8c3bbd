"""Every line an optimization writes to the terminal, and the names it gives its points.

The subscribers and the procedure say things through these functions only, so a line reads
the same wherever it is written from.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from allibot.core.errors import describe
from allibot.core.progress import format_params, format_speed
from allibot.record.results import (
    FINISHED,
    LOG_FILE,
    Best,
    ContextRecommendation,
    OptimizationResult,
    ParetoFront,
    PointSummary,
    Prior,
    Trial,
    TrialStatus,
)
from allibot.tracking.events import Entry, Kind, Point

RESUME = "resume with: python -m allibot resume={run_dir}"


@dataclass(frozen=True)
class Plan:
    """What the lines quote of the run's settings."""

    budget: int  # K_E
    seed_points: int  # K_S
    acquisition: str
    repeats: int
    run_dir: Path
    names: list[str]  # the tuned parameters, in the search space's order


class Stage(StrEnum):
    STARTING = "starting"
    RESUMING = "resuming"
    CHOOSING = "choosing trial"
    MEASURING = "measuring"
    RECOMMENDING = "recommending a point"
    FINDING_FRONT = "finding the Pareto front"
    RECOMMENDING_PER_SLOPE = "recommending a gait per slope"
    SUMMARY = "writing the summary"


@dataclass(frozen=True)
class Doing:
    """What the procedure is doing: said in the one-line error. ``point``: the one being chosen
    (``CHOOSING``, its number) or measured (``MEASURING``); ``trial``: the trial a stop abandons."""

    stage: Stage
    point: Point | None = None
    trial: Trial | None = None
    number: int = 0


def doing(what: Doing) -> str:
    point = what.point
    if what.stage == Stage.CHOOSING:
        return f"choosing trial {what.number}"
    if what.stage != Stage.MEASURING or point is None:
        return str(what.stage)
    if point.kind == Kind.BASELINE:
        return "the baseline"
    if point.kind == Kind.TRIAL:
        return f"trial {point.number} [{point.generator}]{at(point.slope_deg)}"
    if point.slope_deg is None:
        return "confirming the recommended point"
    return f"confirming the gait recommended at {point.slope_deg:+g} deg"


def at(slope_deg: float | None) -> str:
    """`` at +2 deg``: where a point of a contextual run is; nothing without a context."""
    return "" if slope_deg is None else f" at {slope_deg:+g} deg"


def reached(point: PointSummary | Best) -> str:
    """``2/3``: runs of the point that reached the goal."""
    return f"{point.reached}/{point.runs}"


def tuned(params: dict[str, float], names: list[str]) -> dict[str, float]:
    return {n: float(params[n]) for n in names}


def trial_title(point: Point, budget: int) -> str:
    """``trial 3/10 [GP] at +2 deg``."""
    return f"trial {point.number}/{budget} [{point.generator}]{at(point.slope_deg)}"


def label(point: Point, budget: int) -> str:
    """The point as the live page names it."""
    if point.kind == Kind.BASELINE:
        return "baseline"
    if point.kind == Kind.TRIAL:
        return trial_title(point, budget)
    if point.slope_deg is None:
        return f"confirmation ({point.source})"
    return f"confirmation at {point.slope_deg:+g} deg"


def fault(point: Point, budget: int, run: int, reason: str) -> str:
    return f"{label(point, budget)}, run {run + 1}: {reason}"


def measuring(point: Point, budget: int) -> str | None:
    """The transient line while a point runs (None: the baseline has none)."""
    if point.kind == Kind.BASELINE:
        return None
    params = format_params(point.tuned)
    if point.kind == Kind.TRIAL:
        return f"{trial_title(point, budget)} {params} ..."
    where = f" ({point.source})" if point.slope_deg is None else at(point.slope_deg)
    return f"confirming {params}{where}, {point.repeats} run(s) ..."


def episode(point: Point, budget: int, run: int, speed_cm_s: float | None) -> str | None:
    """The transient line after each run of a trial (None for the other points)."""
    if point.kind != Kind.TRIAL:
        return None
    return (
        f"trial {point.number}/{budget} [{point.generator}] run {run + 1}/{point.repeats}: "
        f"{format_speed(speed_cm_s)}"
    )


def with_sem(point: PointSummary) -> str:
    """``6.02 cm/s ± 0.01 (3/3 reached)``."""
    sem = f" ± {point.sem_cm_s:.2f}" if point.sem_cm_s is not None else ""
    return f"{format_speed(point.mean_speed_cm_s)}{sem} ({reached(point)} reached)"


def measured(point: Point, entry: Entry, result: OptimizationResult, budget: int) -> str:
    """The line that stays once a point is measured."""
    params = format_params(point.tuned)
    if point.kind == Kind.BASELINE:
        return f"baseline {params}: {format_speed(entry.measurement.mean_speed_cm_s)}"
    if point.kind == Kind.CONFIRMATION:
        where = f" ({point.source})" if point.slope_deg is None else f"{at(point.slope_deg)} (context)"
        return f"confirmed {params}{where}: {with_sem(entry.measurement)}"
    failed = f" ({entry.status}: {entry.measurement.reason})" if entry.status == TrialStatus.FAILED else ""
    failed += repeated(entry, result.trials)
    best = result.best
    where = "" if result.context is None else at(result.header.slope_deg)
    weight = "" if point.prior_weight is None else f"; prior weight {point.prior_weight:.2f}"
    return (
        f"{trial_title(point, budget)} {params}: {format_speed(entry.measurement.mean_speed_cm_s)}{failed}; "
        f"best{where} {format_speed(best.speed_cm_s if best else None)}{weight}"
    )


def repeated(trial: Trial, trials: list[Trial]) -> str:
    """`` (trial 4's point again)``, `` (the baseline again)`` for a trial at a point already measured.

    The earlier trial is named by the number its own line showed, the evaluations spent up to
    it (``trials``: the run's), not by its index: after a resume an abandoned trial's index is
    skipped, and the two differ."""
    if trial.repeat_of is None:
        return ""
    if trial.repeat_of == 0:
        return " (the baseline again)"
    number = sum(t.status in FINISHED for t in trials if t.index <= trial.repeat_of)
    return f" (trial {number}'s point again)"


def started(result: OptimizationResult, plan: Plan) -> str:
    header, context = result.header, result.context
    if context is None:
        where = f"{header.slope_deg:+g} deg"
    else:
        slopes = ", ".join(f"{s:+g}" for s in context.schedule)
        where = f"slopes {slopes} in turn (one GP over gait and slope, baseline at {header.slope_deg:+g} deg)"
    return (
        f"optimize {header.gait} on {header.terrain} {where} ({header.backend}): K_E={plan.budget}, "
        f"K_S={plan.seed_points}, {plan.acquisition}, {plan.repeats} repeat(s); run dir {plan.run_dir}"
    )


def resumed(plan: Plan, used: int) -> str:
    return f"resumed {plan.run_dir}: {used}/{plan.budget} evaluations done"


def prior_line(prior: Prior) -> str:
    return f"prior: {describe_prior(prior)}"


def live_page(url: str) -> str:
    return f"live page: {url} (on this machine only)"


def live_page_lingers(url: str, how: str, seconds: float) -> str:
    return f"live page: the run {how}; still served at {url} for {seconds:g} s (Ctrl-C ends it)"


def not_in_store(previous: str | None, uri: str, run_id: str | None) -> str:
    return f"MLflow run {previous} is not in {uri}: tracking the record as run {run_id}"


def interrupted(plan: Plan, used: int) -> str:
    return f"interrupted: {used}/{plan.budget} evaluations kept; {RESUME.format(run_dir=plan.run_dir)}"


def failure(what: Doing, exc: Exception) -> str:
    """``trial 3 [GP]: ValueError: ...``: the cause, where it happened."""
    return f"{doing(what)}: {describe(exc)}"


def failed(plan: Plan, error: str, used: int) -> str:
    return (
        f"{error} (traceback in {plan.run_dir / LOG_FILE}); {used}/{plan.budget} evaluations kept; "
        f"{RESUME.format(run_dir=plan.run_dir)}"
    )


def best_trajectory_title(best: Best, names: list[str]) -> str:
    return f"best trial {best.index}: {format_params(tuned(best.params, names))}"


def recommendation(recommended: ContextRecommendation) -> str:
    """``slope +2 deg: A_K=30, A_B=24.1, T=3.12 predicted 6.10 cm/s; confirmed 6.02 cm/s ± 0.01 (3/3 reached)``."""
    confirmation = recommended.confirmation
    done = confirmation is not None and confirmation.status != TrialStatus.RUNNING
    confirmed = f"; confirmed {with_sem(confirmation.measurement)}" if done else ""
    return (
        f"slope {recommended.slope_deg:+g} deg: {format_params(recommended.params)} predicted "
        f"{format_speed(recommended.predicted_speed_cm_s)}{confirmed}"
    )


def summary(result: OptimizationResult, plan: Plan, record: Path, runs_page: str | None) -> str:
    """The closing line; ``runs_page`` None: MLflow has not caught up with the record."""
    best, model, confirmation, front = result.best, result.best_model, result.confirmation, result.pareto_front
    baseline, factor = result.baseline, result.improvement_factor
    parts = [f"best observed{'' if result.context is None else at(result.header.slope_deg)}"]
    parts.append(f" {format_speed(best.speed_cm_s if best else None)}")
    if best:
        parts.append(f" ({reached(best)} reached) at {format_params(tuned(best.params, plan.names))}")
    if model:
        parts.append(f"; model's best {format_params(model.params)}")
    if confirmation:
        parts.append(f"; confirmed {format_speed(confirmation.measurement.mean_speed_cm_s)}")
        if front:
            parts.append(f" ({confirmation.source})")
    if front:
        parts.append(f"; {describe_front(front)}")
    parts.append(f"; baseline {format_speed(baseline.speed_cm_s if baseline else None)}")
    if baseline:
        parts.append(f" ({reached(baseline.measurement)} reached)")
    if factor:
        parts.append(f"; improvement {factor:.2f}x")
    if result.improvement_note:
        parts.append(f" ({result.improvement_note})")
    if result.prior:
        parts.append(f"; prior: {describe_prior(result.prior)}")
    parts.append(f"; wrote {record}; MLflow run {result.mlflow_run_id}")
    if runs_page is None:
        parts.append(f" (not all in MLflow yet: python -m allibot.sync {plan.run_dir})")
    else:
        parts.append(f", runs page {runs_page}")
    return "".join(parts)


def describe_front(front: ParetoFront) -> str:
    """``front of 4 point(s): 4.40-8.10 cm/s, cost of transport 6.20-9.80`` (the model's predictions)."""
    extent = front.extent()
    if "front_min_speed_cm_s" not in extent:
        return "front: no point within the bounds"
    return (
        f"front of {len(front.points)} point(s): {extent['front_min_speed_cm_s']:.2f}-"
        f"{extent['front_max_speed_cm_s']:.2f} cm/s, cost of transport "
        f"{extent['front_min_cost_of_transport']:.2f}-{extent['front_max_cost_of_transport']:.2f}"
    )


def describe_prior(prior: Prior) -> str:
    """``2 run(s) (mujoco rough +0, ...), 46 points; weight 0.83``."""
    where = ", ".join(f"{s.backend} {s.terrain} {s.slope_deg:+g}" for s in prior.sources)
    weight = "" if prior.weight is None else f"; weight {prior.weight:.2f}"
    return f"{len(prior.sources)} run(s) ({where}), {prior.points} points{weight}"
