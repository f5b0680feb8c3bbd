"""The Pareto front of speed and cost of transport, as the record keeps it and the summary tells it."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from allibot.optim.objectives import COST_METRIC, SPEED_METRIC, predicted
from allibot.record.results import FrontPoint, OptimizationResult, ParetoFront


def front_of(
    frontier: Sequence[tuple[Mapping[str, Any], dict, int, str]],
    record: OptimizationResult,
    tuned: Callable[[Mapping[str, Any]], dict[str, float]],
    min_speed_cm_s: float | None,
    max_cost_of_transport: float | None,
) -> ParetoFront:
    """Ax's ``get_pareto_frontier`` (parameters, prediction, trial index, arm name per point) with what
    the record measured at each point, fastest first."""
    points = []
    for params, prediction, index, _ in frontier:
        measured = record.point(int(index))
        points.append(
            FrontPoint(
                int(index),
                tuned(params),
                *predicted(prediction, SPEED_METRIC),
                *predicted(prediction, COST_METRIC),
                measured.mean_speed_cm_s if measured else None,
                measured.mean_cost_of_transport if measured else None,
            )
        )
    points.sort(key=lambda p: -(p.predicted_speed_cm_s or 0.0))
    return ParetoFront(
        points,
        None if min_speed_cm_s is None else float(min_speed_cm_s),
        None if max_cost_of_transport is None else float(max_cost_of_transport),
    )
