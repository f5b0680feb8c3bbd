"""Sim-to-real transfer: how many robot evaluations ``optimizer.prior`` saves, on stand-in robots.

    python benchmarks/bench_transfer.py [--robot 'robot=allibot_lab'] [--tasks thesis3d,gait5d]
        [--arms cold,nominal,calibrated,misleading] [--seeds 10] [--evaluations 15]
        [--prior-evaluations 40] [--calibration-trials 3] [--misleading 'terrain=slip']
        [--reference-points 128] [--transfer prior_mean] [--jobs 1]

The "robot" is a stand-in the model does not share its physics with: ``--robot`` overrides
on the nominal config (default ``robot=allibot_lab``, conf/robot/allibot_lab.yaml, on MuJoCo;
``--robot 'backend=pybullet'`` is the nominal robot on PyBullet, about 15 times slower a
run). The model is the nominal robot on MuJoCo. For every task and seed, one robot
optimization of ``--evaluations`` (K_E) per arm, through ``run_optimize`` as the CLI runs it:

- ``cold``: no prior (today's default: K_S = 3 Sobol points, then the GP);
- ``nominal``: ``optimizer.prior`` = a K_E-evaluation optimization of the nominal model;
- ``calibrated``: the stand-in's first ``--calibration-trials`` trials (a cold start's
  baseline and Sobol points, ``python -m allibot optimizer.max_evaluations=3``) calibrate
  the model (``mode=calibrate``, its default keys), then ``optimizer.prior`` = an
  optimization of the calibrated model. Those trials are robot evaluations: they are
  counted in this arm's figures;
- ``misleading``: ``optimizer.prior`` = an optimization of the model on another terrain
  (``--misleading``, default the slippery floor).

``--transfer`` is the model the prior arms carry their prior with (``optimizer.transfer``);
the cold arm does not depend on it.
Each prior is one optimization of ``--prior-evaluations`` (default 40, as the README's
recipe) on its model: a simulation is cheap, and a prior describes only the part of the
space its runs explored (with 15 on the 5-D task the robot's search was held near the
prior's lesser optimum: docs/transfer.md). The priors and the calibration are made once per
task (seed 0), shared by every seed, and cached by content (their overrides and the allibot
package's source) in benchmarks/.cache/transfer/: a rerun of the same checkout makes none.
Each (seed, arm)'s figures are kept in benchmarks/out/transfer_<task>@<robot>.json (with
``+prior<N>`` before ``.json`` when the priors are not K_E evaluations long, and ``+mtgp``
with ``--transfer mtgp``) as soon as its
run ends, and the table is over every seed there: ``--first-seed 5 --seeds 5`` adds
seeds 5-9 to an earlier run's 0-4, and an invocation that was stopped goes on where it
stopped, the runs already in the file kept (delete the file to start over). ``--jobs 2``
runs two (seed, arm) optimizations at once, each in a process of its own: the figures are
those of one process (a run depends only on its seed and arm), the wall times are each
run's beside the other.
Printed per task and arm: robot evaluations until the best observed point's true value is
within 95 % of the stand-in's optimum (median and quartiles; a run that never gets there
counts as K_E + 1, shown ``>K_E``), the true value at K_E = 5, 10, 15 as a % of the
optimum, the true value of what the run recommends and confirms at K_E (the model's best,
as the run reports it: ``allibot.optim.run.recommended_point``), the prior weight the GP
ended with, and the wall time per robot optimization. A
point's true value is the mean of 3 fresh runs (``bench_peers.SimulatorObjective``); the
optimum is the stand-in's own dense search (``bench_peers.optimum``: ``--reference-points``
Sobol points × 3 runs, Nelder-Mead from the best 3, the finalists rechecked by 20 fresh
runs), made after the runs and cached by the stand-in's overrides in benchmarks/.cache/.
It never comes from the arms' results, so an arm that finds more than the others shows it.

How long on the 2-core machine (MuJoCo stand-in): a robot optimization takes 25-50 s,
so 2 tasks × 4 arms × 10 seeds about 45 min; the priors of 40 evaluations and the
calibration (about 6 min a task alone; 33 min for the 5-D task beside a test suite) add
about 20 min the first time, the optimum's dense search (at most 1269 runs on 5-D) once per
stand-in. With ``--transfer mtgp`` a robot optimization takes far longer: its first race
ran about 2.7 min per GP trial beside a test suite and was stopped (docs/transfer.md).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import shlex
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing.util import Finalize
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_peers import (  # noqa: E402
    CACHE_DIR,
    OUT_DIR,
    SCRATCH,
    TASKS,
    Quiet,
    SimulatorObjective,
    Task,
    allibot_source,
    median_quartiles,
    optimum,
    quiet,
)
from peers_cache import SearchSettings, digest  # noqa: E402

from allibot.config import compose_config  # noqa: E402
from allibot.config.compose import apply_calibration, typed  # noqa: E402
from allibot.config.schema import Transfer  # noqa: E402
from allibot.optim.run import recommended_point, run_optimize  # noqa: E402
from allibot.record.results import RESULT_FILE, OptimizationResult, TrialStatus, load_result  # noqa: E402
from allibot.sim2real.calibration import run_calibrate  # noqa: E402

ARMS = ("cold", "nominal", "calibrated", "misleading")
TARGET = 0.95
CHECKPOINTS = (5, 10, 15)
PRIOR_SEED = 0
PRIOR_CACHE = CACHE_DIR / "transfer"  # priors and calibrations, by content
DONE, FIT_FILE = ".made", "fit.json"


@dataclass
class ArmRun:
    values: list[float]  # true value of the best observed point after each robot evaluation (k = 1..K_E)
    weight: float | None  # the prior weight the GP ended with
    wall_s: float
    # The true value of what the run recommends and confirms at K_E (``recommended_point``);
    # None in results saved before it was scored.
    recommended: float | None = None


@dataclass
class Priors:
    """Per task: the prior run dirs of each arm."""

    dirs: dict[str, list[str]] = field(default_factory=dict)


def optimize(overrides: list[str], name: str, calibration: str | None = None) -> Path:
    run_dir = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=SCRATCH))
    optimize_into(run_dir, overrides, calibration)
    return run_dir


def optimize_into(run_dir: Path, overrides: list[str], calibration: str | None = None) -> None:
    cfg = compose_config([*overrides, f"tracking.uri=sqlite:///{SCRATCH / 'mlflow.db'}"])
    if calibration is not None:
        cfg.calibration = calibration
        apply_calibration(cfg)
    run_optimize(typed(cfg), run_dir, progress=Quiet())


def cached(name: str, key: list, make: Callable[[Path], None]) -> Path:
    """The folder ``make`` fills, made once per ``key`` and this checkout's allibot source
    (benchmarks/.cache/transfer/): a rerun pays only for what changed."""
    path = PRIOR_CACHE / f"{name}-{digest([key, allibot_source()])[:16]}"
    if not (path / DONE).exists():
        scratch = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=SCRATCH))
        make(scratch)
        (scratch / DONE).touch()  # last: a stopped invocation leaves no folder that looks made
        shutil.rmtree(path, ignore_errors=True)
        PRIOR_CACHE.mkdir(parents=True, exist_ok=True)
        shutil.move(scratch, path)
    return path


def make_priors(task: Task, robot: list[str], args: argparse.Namespace) -> Priors:
    base = [*task.overrides, f"seed={PRIOR_SEED}", f"optimizer.max_evaluations={args.prior_evaluations}"]
    priors = Priors()
    start = time.perf_counter()
    if "nominal" in args.arms:
        priors.dirs["nominal"] = [str(cached("nominal", base, lambda d: optimize_into(d, base)))]
    if "misleading" in args.arms:
        misled = [*base, *args.misleading]
        priors.dirs["misleading"] = [str(cached("misleading", misled, lambda d: optimize_into(d, misled)))]
    if "calibrated" in args.arms:
        trials = args.calibration_trials
        robot_trials = [*task.overrides, *robot, f"seed={PRIOR_SEED}", f"optimizer.max_evaluations={trials}"]
        first = cached("first", robot_trials, lambda d: optimize_into(d, robot_trials))
        calibrate = [*task.overrides, "mode=calibrate", f"calibrate.data={first}", f"seed={PRIOR_SEED}"]
        cal_dir = cached("calibration", [robot_trials, calibrate], lambda d: calibrate_into(d, calibrate))
        fitted = json.loads((cal_dir / FIT_FILE).read_text())
        print(f"  calibrated on {trials} robot trials + baseline: " + describe_fit(fitted))
        model = str(cal_dir / "calibrated.yaml")
        prior = cached("calibrated", [base, model, fitted], lambda d: optimize_into(d, base, model))
        priors.dirs["calibrated"] = [str(prior)]
    print(f"  priors ready in {time.perf_counter() - start:.0f} s")
    return priors


def calibrate_into(run_dir: Path, overrides: list[str]) -> None:
    cfg = compose_config([*overrides, f"tracking.uri=sqlite:///{SCRATCH / 'mlflow.db'}"])
    fitted = run_calibrate(typed(cfg), run_dir, progress=Quiet())
    (run_dir / FIT_FILE).write_text(json.dumps(fitted, default=str))


def describe_fit(fitted: dict) -> str:
    values = ", ".join(f"{k}={v:.3g}" for k, v in fitted["parameters"].items())
    at = ", ".join(f"{k.rsplit('.', 1)[-1]} {side}" for k, side in fitted["at_bounds"].items())
    return f"{values} (msle {fitted['before']['msle']:.3g} -> {fitted['after']['msle']:.3g}" + (
        f"; at a bound: {at})" if at else ")"
    )


def robot_run(
    task: Task, robot: list[str], arm: str, priors: Priors, seed: int, args: argparse.Namespace
) -> tuple[OptimizationResult, float]:
    overrides = [*task.overrides, *robot, f"seed={seed}", f"optimizer.max_evaluations={args.evaluations}"]
    if arm != "cold":
        overrides += [f"optimizer.prior=[{','.join(priors.dirs[arm])}]", f"optimizer.transfer={args.transfer}"]
    start = time.perf_counter()
    run_dir = optimize(overrides, f"{arm}-{seed}")
    wall = time.perf_counter() - start
    result = load_result(run_dir / RESULT_FILE)
    shutil.rmtree(run_dir)  # its figures are in the result
    return result, wall


class TrueValues:
    """``truth``'s true value of a point's tuned ``names``, each point measured once."""

    def __init__(self, truth: SimulatorObjective, names: list[str]) -> None:
        self.truth, self.names = truth, names
        self._known: dict[tuple, float] = {}

    def __call__(self, params: dict[str, float]) -> float:
        key = tuple(round(params[n], 6) for n in self.names)
        if key not in self._known:
            self._known[key] = self.truth.true_value({n: params[n] for n in self.names})
        return self._known[key]


def best_observed_values(result: OptimizationResult, true_value: TrueValues) -> list[float]:
    """The true value of the best observed point (baseline included) after each trial."""
    baseline = result.baseline.measurement
    best_params, best_mean = baseline.params, baseline.mean_speed_cm_s or 0.0
    values = []
    for trial in result.trials:
        point = trial.measurement
        if trial.status == TrialStatus.COMPLETED and (point.mean_speed_cm_s or 0.0) > best_mean:
            best_params, best_mean = point.params, point.mean_speed_cm_s
        values.append(true_value(best_params))
    return values


def results_stem(robot_task: Task) -> str:
    return f"transfer_{robot_task.name}"


def results_file(robot_task: Task, args: argparse.Namespace) -> Path:
    """Per task and stand-in; priors of another length than K_E, or another transfer model
    than the prior-mean GP, in a file of their own."""
    longer = f"+prior{args.prior_evaluations}" if args.prior_evaluations != args.evaluations else ""
    model = "" if args.transfer == "prior_mean" else f"+{args.transfer}"
    return OUT_DIR / f"{results_stem(robot_task)}{longer}{model}.json"


def load_runs(path: Path) -> dict[str, dict[str, dict]]:
    """arm -> seed (as a string) -> ArmRun fields, from earlier invocations."""
    return json.loads(path.read_text()) if path.exists() else {}


def stand_in(task: Task, robot: list[str]) -> Task:
    """The task on the stand-in robot (its name keys the sweep's cache and the results file)."""
    return Task(f"{task.name}@{'_'.join(robot).replace('=', '-') or 'nominal'}", [*task.overrides, *robot])


def run_task(task: Task, robot: list[str], args: argparse.Namespace) -> None:
    robot_task = stand_in(task, robot)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(
        f"\n{task.name} on the stand-in ({' '.join(robot)}), K_E {args.evaluations}, "
        f"priors of {args.prior_evaluations} evaluations, seeds {seeds.start}-{seeds.stop - 1}"
    )
    path = results_file(robot_task, args)
    saved = load_runs(path)
    # A (seed, arm) already in the file is kept: a stopped invocation goes on where it stopped.
    todo = [(seed, arm) for seed in seeds for arm in args.arms if str(seed) not in saved.get(arm, {})]
    if len(todo) < len(seeds) * len(args.arms):
        print(f"  {len(seeds) * len(args.arms) - len(todo)} (seed, arm) runs already in {path.name}: kept")
    if todo:
        priors = make_priors(task, robot, args)
        for seed, arm, run in arm_results(task, robot, priors, todo, args):
            saved.setdefault(arm, {})[str(seed)] = asdict(run)
            weight = "" if run.weight is None else f", weight {run.weight:.2f}"
            print(
                f"  seed {seed} {arm:10s} "
                + " ".join(f"{v:.2f}" for v in run.values)
                + f"  ({run.wall_s:.0f} s{weight})"
            )
            # After every run: a stop loses at most the runs under way.
            OUT_DIR.mkdir(exist_ok=True)
            path.write_text(json.dumps(saved, indent=1))
    # The optimum after the runs: it only scales the table (and is cached once made).
    best, note = optimum(robot_task, SearchSettings(points=args.reference_points))
    runs = {
        arm: [ArmRun(**r) for _, r in sorted(saved[arm].items(), key=lambda kv: int(kv[0]))] for arm in args.arms
    }
    print_table(task.name, runs, best, note, calibration_spent(args), args.evaluations, path)


def calibration_spent(args: argparse.Namespace) -> dict[str, int]:
    """The robot evaluations each arm spends before its run (the calibration's trials)."""
    return {"calibrated": args.calibration_trials} if "calibrated" in args.arms else {}


def run_arm(task: Task, robot: list[str], priors: Priors, seed: int, arm: str, args: argparse.Namespace) -> ArmRun:
    """One robot optimization, scored by the stand-in's true values (3 fresh runs per best point)."""
    truth = SimulatorObjective(stand_in(task, robot).overrides, seed, confirm=3, runs=3)  # runs: unused here
    try:
        result, wall = robot_run(task, robot, arm, priors, seed, args)
        true_value = TrueValues(truth, list(task.bounds()))
        values = best_observed_values(result, true_value)
        recommended = recommended_point(result)
        recommendation = true_value(recommended[1]) if recommended is not None else None
    finally:
        truth.close()
    return ArmRun(values, result.prior.weight if result.prior else None, wall, recommendation)


def arm_results(
    task: Task, robot: list[str], priors: Priors, todo: list[tuple[int, str]], args: argparse.Namespace
) -> Iterator[tuple[int, str, ArmRun]]:
    """Each (seed, arm)'s run as it finishes: one after another, or ``--jobs`` at once in processes of
    their own (a run's figures depend only on its seed and arm, not on which process runs it or beside what)."""
    if args.jobs <= 1:
        for seed, arm in todo:
            yield seed, arm, run_arm(task, robot, priors, seed, arm, args)
        return
    # spawn: fresh interpreters, not forks of one holding torch's threads
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(args.jobs, mp_context=context, initializer=job_worker) as pool:
        futures = {pool.submit(run_arm, task, robot, priors, seed, arm, args): (seed, arm) for seed, arm in todo}
        for future in as_completed(futures):
            yield *futures[future], future.result()


def job_worker() -> None:
    """A job's process: quiet like this one, and its scratch folder removed when it ends (a pool's
    processes end without running ``atexit``)."""
    quiet()
    Finalize(None, shutil.rmtree, args=(SCRATCH,), kwargs={"ignore_errors": True}, exitpriority=0)


def print_table(
    name: str,
    runs: dict[str, list[ArmRun]],
    optimum: float,
    note: str,
    spent: dict[str, int],
    budget: int,
    path: Path,
) -> None:
    """The table over every seed in ``path`` (this invocation's and earlier ones'), as % of the
    stand-in's ``optimum`` (its own dense search, ``note`` says which: never the arms' results)."""
    counts = {arm: len(arm_runs) for arm, arm_runs in runs.items()}
    print(f"\n{name}: stand-in optimum {note}; seeds per arm {counts} ({path.name})")
    columns = [
        "arm",
        "evaluations to 95 % (median, q25-q75)",
        *(f"% at {k}" for k in CHECKPOINTS if k <= budget),
        f"recommended at {budget} (%)",
        "prior weight (median)",
        "wall per run",
    ]
    print("| " + " | ".join(columns) + " |")
    print("|---" * len(columns) + "|")
    for arm, arm_runs in runs.items():
        paid = spent.get(arm, 0)
        counts = []
        for r in arm_runs:
            reached = next((k for k, v in enumerate(r.values, start=1) if v >= TARGET * optimum), None)
            counts.append(paid + (reached if reached is not None else budget + 1))
        q50, q25, q75 = median_quartiles(counts)
        # A quartile between the last evaluation and "never" (K_E + 1) is shown as never too.
        shown = [f">{budget + paid}" if c > budget + paid else f"{c:g}" for c in (q50, q25, q75)]
        cells = [f"{shown[0]} ({shown[1]}-{shown[2]})"]
        for k in CHECKPOINTS:
            if k <= budget:
                m, lo, hi = median_quartiles([100 * r.values[k - 1] / optimum for r in arm_runs])
                cells.append(f"{m:.1f} ({lo:.1f}-{hi:.1f})")
        recommended = [100 * r.recommended / optimum for r in arm_runs if r.recommended is not None]
        if recommended:
            m, lo, hi = median_quartiles(recommended)
            missing = len(arm_runs) - len(recommended)
            unscored = f", {missing} runs unscored" if missing else ""
            cells.append(f"{m:.1f} ({lo:.1f}-{hi:.1f}{unscored})")
        else:
            cells.append("-")
        weights = [r.weight for r in arm_runs if r.weight is not None]
        cells.append(f"{statistics.median(weights):.2f}" if weights else "-")
        cells.append(f"{statistics.median(r.wall_s for r in arm_runs):.0f} s")
        label = arm + (f" (+{paid} calibration trials)" if paid else "")
        print(f"| {label} | " + " | ".join(cells) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="robot=allibot_lab", help="the stand-in's overrides, one string")
    parser.add_argument("--tasks", default="thesis3d,gait5d")
    parser.add_argument("--arms", default=",".join(ARMS))
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0, help="to add seeds to an earlier invocation's")
    parser.add_argument("--evaluations", type=int, default=15)
    parser.add_argument("--prior-evaluations", type=int, default=40, help="each prior's optimization")
    parser.add_argument("--calibration-trials", type=int, default=3)
    parser.add_argument("--misleading", default="terrain=slip", help="the misleading prior's overrides")
    parser.add_argument("--reference-points", type=int, default=128)
    parser.add_argument("--transfer", default="prior_mean", choices=list(Transfer), help="optimizer.transfer")
    parser.add_argument(
        "--jobs", type=int, default=1, help="(seed, arm) runs at once, each in a process of its own"
    )
    args = parser.parse_args()
    args.arms = args.arms.split(",")
    args.misleading = shlex.split(args.misleading)
    for arm in args.arms:
        if arm not in ARMS:
            parser.error(f"--arms: unknown arm '{arm}'; allowed: {', '.join(ARMS)}")
    quiet()
    robot = shlex.split(args.robot)
    for name in args.tasks.split(","):
        if name not in TASKS or TASKS[name].overrides is None:
            parser.error(f"--tasks: '{name}' is not a simulator task; allowed: thesis3d, gait5d")
        run_task(TASKS[name], robot, args)


if __name__ == "__main__":
    main()
