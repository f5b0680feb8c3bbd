"""One model across slopes against the slope study: per-slope quality for a third of the evaluations.

    OMP_NUM_THREADS=1 python benchmarks/bench_context.py [--task thesis3d] [--seeds 3] [--first-seed 0]
        [--study-evaluations 15] [--context-evaluations 55] [--context-seed-points 5] [--confirm 3]

The task is the slope study's (``experiment=slope_study``: the trot on the rough floor in MuJoCo,
the thesis's 3-D space A_K, A_B, T, 3 runs a point), at its 11 slopes -5 ... +5 degrees;
``--task gait5d`` tunes the 5-D gait instead (``experiment=gait5d``: body_phase and phase_lag too),
whose optimum is inside the box rather than at a corner. Per seed,
through ``run_optimize`` as the CLI runs them:

- ``study``: the slope study, one optimization per slope, K_E = ``--study-evaluations`` (15) each:
  11 × 15 = 165 evaluations; its recommendation at a slope is that run's model's best
  (``best_model``, the point it confirms);
- ``context``: one optimization with ``optimizer.context=slope`` over [-5, 5], the 11 whole
  slopes in turn, K_E = ``--context-evaluations`` (55, a third of 165; K_S =
  ``--context-seed-points``); its recommendation at a slope is the posterior mean's maximiser
  there (``context.recommendations``).

Every point compared at a slope is measured the same way, by ``--confirm`` (3) fresh runs at that
slope with the same episode seeds for every point (``bench_peers.SimulatorObjective.true_value``):
both methods' recommendations and the slope study's best observed point. The per-slope optimum
is the best such value at that slope over every seed in the results file (both methods'
recommendations and the per-slope runs' best observed points). Printed per slope: the optimum,
each method's median value over seeds as a % of it (and its worst seed), and the goal
(>= 95 % at every slope with <= 1/3 of the evaluations); then the total evaluations and wall
times. Each seed's figures are kept in benchmarks/out/context_<task>.json: ``--first-seed 3
--seeds 2`` adds seeds 3-4 to an earlier run's (delete the file to start over).

The optimizations run one engine each (``optimizer.workers=1``): one core, the results those of
any worker count. How long on the 2-core machine, a seed: thesis3d about 11 min (the slope study
6, the contextual run 3.5, the fresh runs 1), gait5d about 8 min (6, 2, 1).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_peers import OUT_DIR, SimulatorObjective, quiet  # noqa: E402
from bench_transfer import optimize  # noqa: E402

from allibot.record.results import RESULT_FILE, OptimizationResult, load_result  # noqa: E402

SLOPES = [float(s) for s in range(-5, 6)]
TASKS = {
    "thesis3d": ["experiment=slope_study", "optimizer.workers=1"],
    "gait5d": ["experiment=gait5d", "optimizer.workers=1"],
}
TASK = TASKS["thesis3d"]
TARGET = 0.95
RESULTS = OUT_DIR / "context_thesis3d.json"


@dataclass
class SlopeFigures:
    """At one slope, for one seed: the points compared and their values from fresh runs (cm/s)."""

    context_params: dict[str, float]
    context_value: float
    context_predicted: float | None
    study_params: dict[str, float]
    study_value: float  # the slope study's recommendation (its model's best), measured fresh
    study_best_observed_params: dict[str, float]
    study_best_observed_value: float  # the slope study's best observed point, measured fresh


@dataclass
class SeedRun:
    slopes: dict[str, SlopeFigures] = field(default_factory=dict)  # slope (as "%g") -> figures
    study_evaluations: int = 0
    context_evaluations: int = 0
    study_wall_s: float = 0.0
    context_wall_s: float = 0.0


def tuned(result: OptimizationResult, params: dict[str, float]) -> dict[str, float]:
    return {n: float(params[n]) for n in result.search_space}


def evaluations(result: OptimizationResult) -> int:
    return sum(t.status in ("completed", "failed") for t in result.trials)


def run_seed(seed: int, args: argparse.Namespace) -> SeedRun:
    run = SeedRun()
    study: dict[float, OptimizationResult] = {}
    start = time.perf_counter()
    for slope in SLOPES:
        run_dir = optimize(
            [*TASK, f"slope={slope:g}", f"seed={seed}", f"optimizer.max_evaluations={args.study_evaluations}"],
            f"study{slope:+g}-{seed}",
        )
        study[slope] = load_result(run_dir / RESULT_FILE)
        run.study_evaluations += evaluations(study[slope])
    run.study_wall_s = time.perf_counter() - start
    print(f"  seed {seed}: slope study, {run.study_evaluations} evaluations in {run.study_wall_s:.0f} s")
    start = time.perf_counter()
    run_dir = optimize(
        [
            *TASK,
            "optimizer.context=slope",
            "optimizer.context_range=[-5,5]",
            f"seed={seed}",
            f"optimizer.max_evaluations={args.context_evaluations}",
            f"optimizer.seed_points={args.context_seed_points}",
        ],
        f"context-{seed}",
    )
    context = load_result(run_dir / RESULT_FILE)
    run.context_wall_s = time.perf_counter() - start
    run.context_evaluations = evaluations(context)
    print(f"  seed {seed}: contextual, {run.context_evaluations} evaluations in {run.context_wall_s:.0f} s")
    for slope in SLOPES:
        truth = SimulatorObjective([*TASK, f"slope={slope:g}"], seed, confirm=args.confirm)
        try:
            one = study[slope]
            recommended = context.context.recommendation_at(slope)
            source = one.best_model.params if one.best_model else one.best.params
            figures = SlopeFigures(
                context_params=dict(recommended.params),
                context_value=truth.true_value(dict(recommended.params)),
                context_predicted=recommended.predicted_speed_cm_s,
                study_params=tuned(one, source),
                study_value=truth.true_value(tuned(one, source)),
                study_best_observed_params=tuned(one, one.best.params),
                study_best_observed_value=truth.true_value(tuned(one, one.best.params)),
            )
        finally:
            truth.close()
        run.slopes[f"{slope:g}"] = figures
        print(
            f"    {slope:+g} deg: context {figures.context_value:.2f} cm/s, study {figures.study_value:.2f} "
            f"(its best observed {figures.study_best_observed_value:.2f})"
        )
    return run


def load_runs() -> dict[str, SeedRun]:
    if not RESULTS.exists():
        return {}
    runs = {}
    for seed, data in json.loads(RESULTS.read_text()).items():
        slopes = {s: SlopeFigures(**f) for s, f in data.pop("slopes").items()}
        runs[seed] = SeedRun(slopes=slopes, **data)
    return runs


def print_table(runs: dict[str, SeedRun]) -> None:
    seeds = sorted(runs, key=int)
    print(
        f"\nthe trot on the rough floor, MuJoCo, {TASK[0]}; seeds {', '.join(seeds)} ({RESULTS.name}); "
        "values: mean of fresh runs at each slope, % of the per-slope optimum (median over seeds, worst seed)"
    )
    print(
        "| slope (deg) | optimum (cm/s) | contextual % | slope study % | contextual ≥ 95 %: median, every seed |"
    )
    print("|---|---|---|---|---|")
    met, met_median = [], []
    for slope in SLOPES:
        key = f"{slope:g}"
        figures = [runs[s].slopes[key] for s in seeds]
        optimum = max(v for f in figures for v in (f.context_value, f.study_value, f.study_best_observed_value))
        context = [100 * f.context_value / optimum for f in figures]
        study = [100 * f.study_value / optimum for f in figures]
        met.append(min(context) >= 100 * TARGET)
        met_median.append(statistics.median(context) >= 100 * TARGET)
        print(
            f"| {slope:+g} | {optimum:.2f} | {statistics.median(context):.1f} ({min(context):.1f}) "
            f"| {statistics.median(study):.1f} ({min(study):.1f}) "
            f"| {'yes' if met_median[-1] else 'no'}, {'yes' if met[-1] else 'no'} |"
        )
    study_evals = statistics.median(runs[s].study_evaluations for s in seeds)
    context_evals = statistics.median(runs[s].context_evaluations for s in seeds)
    print(
        f"\nevaluations: slope study {study_evals:g} (11 × K_E), contextual {context_evals:g} "
        f"({context_evals / study_evals:.2f} of it); wall per seed (median): slope study "
        f"{statistics.median(runs[s].study_wall_s for s in seeds):.0f} s, contextual "
        f"{statistics.median(runs[s].context_wall_s for s in seeds):.0f} s"
    )
    third = context_evals <= study_evals / 3
    print(
        f"goal (≥ {100 * TARGET:.0f} % at each of the {len(SLOPES)} slopes with ≤ 1/3 of the evaluations"
        f"{'' if third else '; more than a third spent'}): the median over seeds meets it at "
        f"{met_median.count(True)} of {len(SLOPES)} slopes, every seed at {met.count(True)}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(TASKS), default="thesis3d")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first-seed", type=int, default=0, help="to add seeds to an earlier invocation's")
    parser.add_argument("--study-evaluations", type=int, default=15)
    parser.add_argument("--context-evaluations", type=int, default=55)
    parser.add_argument("--context-seed-points", type=int, default=5)
    parser.add_argument("--confirm", type=int, default=3)
    parser.add_argument("--table", action="store_true", help="print the table of the saved seeds, run nothing")
    args = parser.parse_args()
    global TASK, RESULTS
    TASK, RESULTS = TASKS[args.task], OUT_DIR / f"context_{args.task}.json"
    quiet()
    runs = load_runs()
    if not args.table:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            runs[str(seed)] = run_seed(seed, args)
            OUT_DIR.mkdir(exist_ok=True)
            RESULTS.write_text(json.dumps({s: asdict(r) for s, r in runs.items()}, indent=1))
    if not runs:
        parser.error(f"no seeds in {RESULTS}")
    print_table(runs)


if __name__ == "__main__":
    main()
