"""A synthetic robot and prior for the transfer tests: a 2-D speed landscape, the Ax loop, and records.

The "robot" is a Gaussian bump of speed over the unit square; a prior is the points of an
earlier optimization (its record, as ``result.json`` holds it) of the same bump, or of a
bump somewhere else (a misleading simulator).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.stats import qmc

from allibot.record.results import (
    Baseline,
    EvaluateResult,
    Header,
    OptimizationResult,
    PointSummary,
    RunStatus,
    Trial,
    TrialStatus,
    save_result,
)

NAMES = ("a", "b")
SPACE = {"a": [0.0, 1.0], "b": [0.0, 1.0]}
BASELINE = {"a": 0.3, "b": 0.3}


def bump(peak: tuple[float, float], width: float = 0.2, floor: float = 2.0, height: float = 6.0):
    """Speed (cm/s): ``floor`` far away, ``floor + height`` at ``peak``."""

    def speed(p: dict[str, float]) -> float:
        d2 = (p["a"] - peak[0]) ** 2 + (p["b"] - peak[1]) ** 2
        return floor + height * math.exp(-d2 / (2 * width**2))

    return speed


def prior_points(speed, n: int = 32, seed: int = 7) -> list[tuple[dict[str, float], float]]:
    unit = qmc.Sobol(2, scramble=True, seed=seed).random(n)
    return [({"a": float(a), "b": float(b)}, speed({"a": float(a), "b": float(b)})) for a, b in unit]


def measured(params: dict[str, float], speed: float, **runs) -> PointSummary:
    """One run of ``params`` at ``speed``; ``runs``: its other per-run fields."""
    return PointSummary(params=params, speeds_cm_s=[speed], mean_speed_cm_s=speed, **runs)


def write_evaluation(run_dir: Path, params: dict[str, float], speed: float) -> Path:
    """``mode=evaluate``'s record of one point."""
    header = Header("evaluate", "mujoco", "rough", 0.0, "trot", 0)
    point = measured(params, speed, travel_times_s=[10.0], episode_statuses=["reached"])
    result = EvaluateResult(header=header, measurement=point, reached_goal=[True], reasons=[""])
    run_dir.mkdir(parents=True, exist_ok=True)
    save_result(run_dir / "result.json", result)
    return run_dir


def write_record(
    run_dir: Path,
    points: list[tuple[dict[str, float], float]],
    gait: str = "trot",
    space: dict[str, list[float]] | None = None,
) -> Path:
    """An optimization's record holding ``points``: the first as its baseline, the rest as trials."""
    header = Header("optimize", "mujoco", "rough", 0.0, gait, 0)
    (first, first_speed), *rest = points
    result = OptimizationResult(header, status=RunStatus.COMPLETED, search_space=space or SPACE)
    result.baseline = Baseline(measurement=measured(first, first_speed))
    result.trials = [
        Trial(measurement=measured(p, v), index=i + 1, status=TrialStatus.COMPLETED, generator="GP")
        for i, (p, v) in enumerate(rest)
    ]
    run_dir.mkdir(parents=True, exist_ok=True)
    save_result(run_dir / "result.json", result)
    return run_dir


class Loop:
    """This project's generation strategy in an Ax ``Client`` on the 2-D square, the baseline attached first."""

    def __init__(self, prior=None, seed_points: int = 3, seed: int = 0, transfer: str = "prior_mean") -> None:
        from ax.api.client import Client
        from ax.api.configs import RangeParameterConfig

        from allibot.optim.ax_loop import quiet_ax
        from allibot.optim.strategy import build_strategy

        quiet_ax()
        self.client = Client(random_seed=seed)
        self.client.configure_experiment(
            parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=(0.0, 1.0)) for n in NAMES]
        )
        self.client.configure_optimization(objective="speed")
        self.strategy = build_strategy(
            "bo", "ei_plus", seed_points, 2, seed, 0.5, prior=prior, bounds=[(0.0, 1.0)] * 2, transfer=transfer
        )
        self.client.set_generation_strategy(self.strategy)
        self.points: list[dict[str, float]] = []

    def tell(self, index: int, value: float) -> None:
        self.client.complete_trial(trial_index=index, raw_data={"speed": value})

    def attach(self, params: dict[str, float], value: float) -> None:
        self.tell(self.client.attach_trial(parameters=dict(params)), value)

    def step(self, speed) -> tuple[dict[str, float], float]:
        ((index, params),) = self.client.get_next_trials(max_trials=1).items()
        params = {k: float(v) for k, v in params.items()}
        value = speed(params)
        self.tell(index, value)
        self.points.append(params)
        return params, value

    def weight(self) -> float | None:
        from allibot.optim.ax_private import fitted_model
        from allibot.optim.strategy import GP_NODE, prior_weight

        model = fitted_model(self.strategy, GP_NODE)
        return None if model is None else prior_weight(model)


def distance(p: dict[str, float], q: tuple[float, float]) -> float:
    return float(np.hypot(p["a"] - q[0], p["b"] - q[1]))
