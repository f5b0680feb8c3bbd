"""Sample efficiency of the optimizers on the default task, and the default run's wall time.

    python benchmarks/bench_sample_efficiency.py [--seeds 5] [--reference-points 256]

For EI-plus, NEI, Sobol and random search (the same K_E = 15, K_S = 3, 3 repeats), over
several seeds: the best-so-far mean speed after each evaluation, as a percentage of a
reference, the best mean speed of a large Sobol sweep of the same search space. Prints
the median over seeds at a few budgets, and the wall time of each optimization (the
thesis default, start to finish, MLflow included). Figures, not assertions.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.stats import qmc

from allibot.config import load_config
from allibot.core.progress import Progress
from allibot.env.experiment import Experiment
from allibot.optim.run import run_optimize
from allibot.record.results import OptimizationResult

STRATEGIES = {
    "ei_plus": ["optimizer=ei_plus"],
    "nei": ["optimizer=ei_plus", "optimizer.acquisition=nei", "optimizer.name=nei"],
    "sobol": ["optimizer=sobol"],
    "random": ["optimizer=random"],
}
BUDGETS = (3, 5, 8, 10, 15)


class Quiet(Progress):
    def log(self, text: str) -> None:  # keep the table readable
        pass


def reference_speed(points: int, repeats: int) -> tuple[float, dict[str, float]]:
    cfg = load_config(["mode=evaluate", f"optimizer.repeats={repeats}"])
    exp = Experiment.of(cfg)
    names = list(cfg.gait.search_space)
    bounds = np.array([cfg.gait.search_space[n] for n in names], float)
    unit = qmc.Sobol(d=len(names), scramble=True, seed=12345).random(points)
    best, best_params = -1.0, {}
    for i, u in enumerate(unit):
        tuned = dict(zip(names, bounds[:, 0] + u * (bounds[:, 1] - bounds[:, 0]), strict=True))
        speed = exp.evaluate_point(exp.params_with(tuned), repeats, point=10_000 + i).mean_speed_cm_s or 0.0
        if speed > best:
            best, best_params = speed, tuned
    exp.close()
    return best, best_params


def best_so_far(result: OptimizationResult) -> list[float]:
    """The record's best-so-far, 0 before the first completed trial."""
    return [b or 0.0 for b in result.best_so_far()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--reference-points", type=int, default=256)
    parser.add_argument("--strategies", nargs="+", default=list(STRATEGIES))
    args = parser.parse_args()

    start = time.perf_counter()
    reference, ref_params = reference_speed(args.reference_points, repeats=1)
    print(
        f"reference: best of {args.reference_points} Sobol points = {reference:.2f} cm/s at "
        + ", ".join(f"{k}={v:.3g}" for k, v in ref_params.items())
        + f" ({time.perf_counter() - start:.0f} s)"
    )

    curves: dict[str, list[list[float]]] = {}
    walls: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        uri = f"sqlite:///{Path(tmp) / 'mlflow.db'}"
        for name in args.strategies:
            for seed in range(args.seeds):
                cfg = load_config([*STRATEGIES[name], f"seed={seed}", f"tracking.uri={uri}"])
                t0 = time.perf_counter()
                result = run_optimize(cfg, Path(tmp) / f"{name}-{seed}", progress=Quiet())
                walls.setdefault(name, []).append(time.perf_counter() - t0)
                curves.setdefault(name, []).append(best_so_far(result))
                print(
                    f"  {name:8s} seed {seed}: best {curves[name][-1][-1]:.2f} cm/s, {walls[name][-1]:.1f} s",
                    flush=True,
                )

    header = "strategy  " + "".join(f"  @{b:<2d} evals" for b in BUDGETS) + "   wall s (median)"
    print("\nmedian best-so-far, % of the reference, over", args.seeds, "seeds")
    print(header)
    for name, runs in curves.items():
        cells = "".join(f"  {100 * statistics.median(r[b - 1] for r in runs) / reference:9.1f}" for b in BUDGETS)
        print(f"{name:9s}{cells}   {statistics.median(walls[name]):8.1f}")


if __name__ == "__main__":
    main()
