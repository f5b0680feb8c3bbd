"""What Ax is asked to optimize (``optimizer.objectives``) and what it is told of a measured point.

One objective, the thesis's: the mean speed. Two: the mean speed, maximized, and the mean
electrical cost of transport, minimized; Ax then searches for the Pareto front of the two.
"""

from __future__ import annotations

import math

import numpy as np

from allibot.config.schema import Objective, OptimizerConfig
from allibot.record.results import PointSummary

# The Ax metrics, named as the record names the points' means.
SPEED_METRIC = "speed_cm_s"
COST_METRIC = "cost_of_transport"


def is_multi_objective(opt: OptimizerConfig) -> bool:
    """``optimizer.objectives`` holds the cost of transport besides the speed."""
    return Objective.cost_of_transport in opt.objectives


def ax_objective(opt: OptimizerConfig) -> str:
    """Ax's objective string: ``speed_cm_s``, or ``speed_cm_s, -cost_of_transport`` (minus: minimized)."""
    return f"{SPEED_METRIC}, -{COST_METRIC}" if is_multi_objective(opt) else SPEED_METRIC


def ax_bounds(opt: OptimizerConfig) -> list[str]:
    """``optimizer.min_speed_cm_s`` and ``max_cost_of_transport`` as outcome constraints; on objectives,
    Ax makes them the front's objective thresholds (the hypervolume's reference point)."""
    if opt.min_speed_cm_s is None:
        return []
    return [
        f"{SPEED_METRIC} >= {opt.min_speed_cm_s}",
        f"{COST_METRIC} <= {opt.max_cost_of_transport}",
    ]


def predicted(prediction: dict, metric: str) -> tuple[float | None, float | None]:
    """A metric's (mean, standard error) in an Ax prediction; None for what is missing or not finite."""
    mean, sem = prediction.get(metric, (None, None))
    return _finite(mean), _finite(sem)


def _finite(value: float | None) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def cost_sem(point: PointSummary) -> float | None:
    """Standard error of the point's mean cost of transport (None with fewer than two runs' values)."""
    costs = [c for c in point.costs_of_transport if c is not None]
    return float(np.std(costs, ddof=1) / math.sqrt(len(costs))) if len(costs) > 1 else None
