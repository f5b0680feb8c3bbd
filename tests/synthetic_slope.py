"""A synthetic slope landscape for the contextual tests: the trot's best A_K moves with the slope.

Speed (cm/s) over the thesis's 3-D space: a bowl in (A_K, A_B, T) whose centre's A_K is
``best_knee(slope)`` (from 17 deg at -5 to 28 deg at +5), lower uphill; known in closed form, so
a recommendation can be checked against the true best gait per slope.
"""

from __future__ import annotations

from allibot.record.results import PointSummary

SPACE = {"A_K": (15.0, 30.0), "A_B": (15.0, 30.0), "T": (3.0, 6.0)}


def best_knee(slope_deg: float) -> float:
    """The A_K of the fastest gait at ``slope_deg``: more knee lift uphill."""
    return 22.5 + 1.1 * slope_deg


def speed(params: dict[str, float], slope_deg: float) -> float:
    knee = (params["A_K"] - best_knee(slope_deg)) / 7.5
    body = (params["A_B"] - 25.0) / 7.5
    period = (params["T"] - 4.0) / 1.5
    return 8.0 - 0.3 * slope_deg - 3.0 * knee**2 - 1.0 * body**2 - 1.0 * period**2


def measured(params: dict[str, float], slope_deg: float) -> PointSummary:
    """The point as the loop measures one: a single noise-free run that reached the goal."""
    value = speed(params, slope_deg)
    return PointSummary(
        params=dict(params),
        speeds_cm_s=[value],
        mean_speed_cm_s=value,
        travel_times_s=[10.0],
        episode_statuses=["reached"],
    )
