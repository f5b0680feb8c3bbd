"""One model across slopes (``optimizer.context=slope``): the slope is an input of the GP that the
optimizer observes but does not choose (docs/optimizer.md, "Context").

The slope is an extra Ax range parameter over ``optimizer.context_range``, fixed for every trial
(``Client.get_next_trials(fixed_parameters=...)``: the Sobol points and the acquisition's maximiser
keep it) by a round-robin schedule. The model therefore learns the speed as a function of
(gait, slope), and is asked at the end, per slope, for the gait whose posterior mean is highest.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from allibot.config.schema import OptimizerConfig

CONTEXT_PARAMETER = "slope_deg"  # the Ax parameter; the record's trials name the slope the same way
# The posterior mean's maximiser: a scrambled Sobol set over the gait box and every sampled gait, then
# a second set in a box LOCAL_WIDTH of each range wide around the best. The mean is smooth and cheap to
# predict; 3-5 tuned names need no gradient search for the 0.1 % that matters here.
CANDIDATES = 1024
LOCAL_CANDIDATES = 256
LOCAL_WIDTH = 0.1

Predict = Callable[[list[dict[str, float]]], list[tuple[float | None, float | None]]]


def context_schedule(opt: OptimizerConfig) -> list[float]:
    """The slopes a contextual run's trials visit in turn: ``optimizer.context_schedule``, or every
    whole degree of ``optimizer.context_range``, ascending."""
    if opt.context_schedule is not None:
        return list(opt.context_schedule)
    low, high = opt.context_range
    return [float(s) for s in range(math.ceil(low), math.floor(high) + 1)]


def slope_for(schedule: Sequence[float], evaluation: int) -> float:
    """The slope of the ``evaluation``-th evaluation (1-based, completed and failed trials counted):
    the schedule in turn. An abandoned trial spends no evaluation, so its replacement runs where it would have."""
    return float(schedule[(evaluation - 1) % len(schedule)])


def recommended_slopes(schedule: Sequence[float]) -> list[float]:
    """The slopes a finished run recommends a gait for: each schedule value once, ascending."""
    return sorted({float(s) for s in schedule})


def posterior_mean_maximiser(
    predict: Predict,
    space: dict[str, tuple[float, float]],
    slope_deg: float,
    sampled: Sequence[dict[str, float]],
    seed: int,
) -> tuple[dict[str, float], float | None, float | None]:
    """The tuned parameters in ``space`` where the model's mean speed at ``slope_deg`` is highest, with
    its predicted mean and standard error there. ``predict`` maps points (tuned names and the slope) to
    (mean, sem); ``sampled``: the gaits measured so far (at any slope), candidates too."""
    from scipy.stats import qmc  # here, not at the start of every run (scipy: 0.7 s of imports)

    names = list(space)
    low = np.array([space[n][0] for n in names])
    high = np.array([space[n][1] for n in names])
    unit = qmc.Sobol(len(names), scramble=True, seed=seed).random(CANDIDATES)
    candidates = [low + u * (high - low) for u in unit]
    candidates += [np.array([float(p[n]) for n in names]) for p in sampled]
    best, best_mean, best_sem = _best_of(predict, names, candidates, slope_deg)
    half = LOCAL_WIDTH * (high - low) / 2
    near_low, near_high = np.maximum(best - half, low), np.minimum(best + half, high)
    unit = qmc.Sobol(len(names), scramble=True, seed=seed + 1).random(LOCAL_CANDIDATES)
    local = [near_low + u * (near_high - near_low) for u in unit]
    point, mean, sem = _best_of(predict, names, [best, *local], slope_deg)
    if best_mean is not None and (mean is None or mean < best_mean):
        point, mean, sem = best, best_mean, best_sem
    return {n: float(v) for n, v in zip(names, point, strict=True)}, mean, sem


def _best_of(
    predict: Predict, names: list[str], candidates: list[np.ndarray], slope_deg: float
) -> tuple[np.ndarray, float | None, float | None]:
    points = [
        {**{n: float(v) for n, v in zip(names, c, strict=True)}, CONTEXT_PARAMETER: slope_deg} for c in candidates
    ]
    predictions = predict(points)
    means = np.array([m if m is not None else -np.inf for m, _ in predictions])
    i = int(np.argmax(means))
    mean, sem = predictions[i]
    return candidates[i], mean, sem
