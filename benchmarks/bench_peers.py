"""Peers race: this project's Bayesian optimization against other BO libraries, same objectives, same budget.

    pip install -e .[bench]            # the peers: Optuna, scikit-optimize, bayesian-optimization, SMAC3
    python benchmarks/bench_peers.py [--tasks thesis3d,gait5d,hartmann3] [--methods ei_plus,optuna_gp,...]
        [--acquisitions nei,ucb] [--set optimizer.seed_points=5 ...] [--seeds 10] [--evaluations 15]
        [--confirm 3] [--reference-points 256]

What it measures: for every task, method and seed, one optimization of K_E evaluations,
then the TRUE value of the point the method recommends (its own pick: the model's best for
Ax, the best observation for most peers), as a percentage of the task's optimum. On the
simulator tasks an evaluation is the mean speed of ``optimizer.repeats`` (3) runs through
``Experiment.evaluate_point`` (a run that fails counts 0), the true value is the mean of
``--confirm`` fresh runs at the recommended point, and the optimum is the larger of a dense
Sobol sweep (``--reference-points`` points, 3 runs each, cached in benchmarks/.cache/) and
the best confirmed value any method reached. On ``hartmann3`` (noisy Hartmann-3, sigma 0.1)
the true value is the noise-free function and the optimum its known 3.86278.

Tasks: ``thesis3d`` (the default config: trot, rough floor 0 deg, A_K, A_B, T), ``gait5d``
(``experiment=gait5d``: body_phase and phase_lag too), ``hartmann3``.
Methods: ``ei_plus`` (this project, ``run_optimize`` end to end, baseline included outside
K_E; on hartmann3 its generation strategy through the Ax Client, no baseline) and any other
acquisition of this project given with ``--acquisitions`` (``--set`` overrides this project's
config for all of them, e.g. ``optimizer.seed_points=5``: a variant to race); ``ax_default`` (Ax's own
generation strategy); ``optuna_tpe``, ``optuna_gp``, ``skopt_gp``, ``bayes_opt``, ``smac``
(BlackBoxFacade, a GP; told the objective is noisy, it evaluates its incumbent again, so it
visits fewer distinct points); ``sobol``; ``random``. The model-based peers start from
``INIT_POINTS`` = 3 initial points, this project's K_S (their defaults, 5 to 10, would spend
most of a budget of 15 on them); Ax's default keeps its own. Seeded throughout (Optuna's TPE
and bayes_opt draw the same initial points for a seed); SMAC's choices also follow Python's hash
seed: run with PYTHONHASHSEED=0 to reproduce them.

Prints per task and method the median and quartiles of the percentage over seeds, the
median number of distinct points evaluated and the median wall time of an optimization,
and plots the median best-so-far observed value per evaluation in benchmarks/out/.

How long, on the 2-core development machine: one simulated run takes about 0.3 s, an
evaluation (3 runs) about 0.9 s, so a simulator optimization spends about 14 s simulating and
0 (Sobol, random, TPE) to about 1 s per suggestion fitting (skopt, bayes_opt, SMAC; Ax and
Optuna's GP about 0.5 s): 15 to 30 s, about 190 s for the 9 methods of one seed. A full run
(3 tasks, 9 methods, 10 seeds, K_E = 15) takes about 1 h 30 min: about 32 min per simulator
task, plus 4 min for its reference sweep (256 x 3 runs, once, then cached), and about 10 min
for hartmann3 (fitting only). Run a part with --tasks and --methods.
"""

from __future__ import annotations

import argparse
import atexit
import importlib
import json
import logging
import math
import random
import shutil
import statistics
import tempfile
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
import torch
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from scipy.stats import qmc

from allibot.config import load_config
from allibot.core.progress import Progress
from allibot.env.experiment import Experiment
from allibot.optim.ax_private import refit_current_node
from allibot.optim.run import run_optimize
from allibot.optim.strategy import ACQUISITIONS, build_strategy

if TYPE_CHECKING:
    from ax.generation_strategy.generation_strategy import GenerationStrategy

HERE = Path(__file__).resolve().parent
CACHE_DIR = HERE / ".cache"
OUT_DIR = HERE / "out"
SCRATCH = Path(tempfile.mkdtemp(prefix="bench_peers-"))  # run dirs and the MLflow store of ei_plus runs
atexit.register(shutil.rmtree, SCRATCH, ignore_errors=True)

INIT_POINTS = 3  # the model-based peers' initial design, this project's K_S
HARTMANN_MAX = 3.86278  # at (0.114614, 0.555649, 0.852547)
HARTMANN_NOISE = 0.1
REFERENCE_SEED = 12345
CONFIRM_POINT = 10_000  # point index of the confirmation runs: 10_000 + seed
SWEEP_POINT = 100_000  # point index of the reference sweep's runs: 100_000 + i

Point = dict[str, float]
Bounds = dict[str, tuple[float, float]]


class Observation(NamedTuple):
    point: Point
    value: float


class Objective(Protocol):
    """One task for one method and seed: noisy observations, and the true value of a point."""

    overrides: list[str] | None  # the config overrides of a simulator task (seed included); None otherwise

    def __call__(self, point: Point) -> float: ...

    def true_value(self, point: Point) -> float: ...

    def close(self) -> None: ...


Run = tuple[Point, list[Observation]]  # (the recommended point, every evaluation in order)
Adapter = Callable[[Objective, Bounds, int, int], Run]  # (objective, bounds, budget, seed) -> Run


# ----------------------------------------------------------------------------- objectives
class SimulatorObjective:
    """The gait's mean speed (cm/s) over ``optimizer.repeats`` runs; a point whose runs all failed is 0."""

    def __init__(self, overrides: list[str], seed: int, confirm: int) -> None:
        self.overrides = [*overrides, f"seed={seed}"]
        cfg = load_config(self.overrides)
        self.experiment = Experiment.of(cfg)
        self.repeats = cfg.optimizer.repeats
        self.seed, self.confirm, self.calls = seed, confirm, 0

    def speed(self, point: Point, repeats: int, index: int) -> float:
        result = self.experiment.evaluate_point(self.experiment.params_with(point), repeats, point=index)
        speed = result.mean_speed_cm_s
        return 0.0 if speed is None else speed

    def __call__(self, point: Point) -> float:
        self.calls += 1  # point 0 is the project's baseline; the peers' evaluations are 1, 2, ...
        return self.speed(point, self.repeats, self.calls)

    def true_value(self, point: Point) -> float:
        return self.speed(point, self.confirm, CONFIRM_POINT + self.seed)

    def close(self) -> None:
        self.experiment.close()


_HARTMANN_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
_HARTMANN_A = np.array([[3.0, 10, 30], [0.1, 10, 35], [3.0, 10, 30], [0.1, 10, 35]])
_HARTMANN_P = 1e-4 * np.array([[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547], [381, 5743, 8828]])


def hartmann3(point: Point) -> float:
    """The Hartmann-3 function, negated to be maximised: 3.86278 at its maximum."""
    x = np.array([point["x1"], point["x2"], point["x3"]])
    return float(_HARTMANN_ALPHA @ np.exp(-np.sum(_HARTMANN_A * (x - _HARTMANN_P) ** 2, axis=1)))


class HartmannObjective:
    overrides = None

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, point: Point) -> float:
        return hartmann3(point) + float(self.rng.normal(0.0, HARTMANN_NOISE))

    def true_value(self, point: Point) -> float:
        return hartmann3(point)

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class Task:
    name: str
    overrides: list[str] | None  # None: the synthetic Hartmann-3

    def bounds(self) -> Bounds:
        if self.overrides is None:
            return {f"x{i}": (0.0, 1.0) for i in (1, 2, 3)}
        space = load_config(self.overrides).gait.search_space
        return {name: (float(lo), float(hi)) for name, (lo, hi) in space.items()}

    def objective(self, seed: int, confirm: int) -> Objective:
        if self.overrides is None:
            return HartmannObjective(seed)
        return SimulatorObjective(self.overrides, seed, confirm)


TASKS = {
    "thesis3d": Task("thesis3d", []),
    "gait5d": Task("gait5d", ["experiment=gait5d"]),
    "hartmann3": Task("hartmann3", None),
}


# ----------------------------------------------------------------------------- adapters
class Quiet(Progress):
    def log(self, text: str) -> None:  # the race prints its own lines
        pass


class Recorder:
    """Wraps an objective: every evaluation, in order, for the adapter to return."""

    def __init__(self, objective: Objective) -> None:
        self.objective = objective
        self.observed: list[Observation] = []

    def __call__(self, point: Mapping[str, float]) -> float:
        point = {k: float(v) for k, v in point.items()}
        value = self.objective(point)
        self.observed.append(Observation(point, value))
        return value

    def best(self) -> Run:
        return max(self.observed, key=lambda o: o.value).point, self.observed


def scaled(unit: np.ndarray, bounds: Bounds) -> list[Point]:
    lo, hi = np.array(list(bounds.values())).T
    return [dict(zip(bounds, map(float, lo + u * (hi - lo)), strict=True)) for u in unit]


def project(
    objective: Objective,
    bounds: Bounds,
    budget: int,
    seed: int,
    acquisition: str = "ei_plus",
    settings: tuple[str, ...] = (),
) -> Run:
    """This project's optimizer: ``run_optimize`` as the CLI runs it; on hartmann3 its strategy in an Ax Client.

    ``settings``: config overrides (``--set``) on top of the task's."""
    if objective.overrides is None:
        return _project_strategy(objective, bounds, budget, seed, acquisition, settings)
    run_dir = Path(tempfile.mkdtemp(dir=SCRATCH))
    cfg = load_config(
        [
            *objective.overrides,
            f"optimizer.acquisition={acquisition}",
            f"optimizer.max_evaluations={budget}",
            f"tracking.uri=sqlite:///{SCRATCH / 'mlflow.db'}",
            *settings,
        ]
    )
    result = run_optimize(cfg, run_dir, progress=Quiet())
    # The model's pick once the record has one; the best trial; the baseline if every trial failed.
    best = getattr(result, "best_model", None) or result.best or result.baseline.measurement
    measured = [t.measurement for t in result.trials]
    observed = [Observation({n: p.params[n] for n in bounds}, p.mean_speed_cm_s or 0.0) for p in measured]
    return {n: float(best.params[n]) for n in bounds}, observed


def _project_strategy(
    objective: Objective, bounds: Bounds, budget: int, seed: int, acquisition: str, settings: tuple[str, ...]
) -> Run:
    opt = load_config(list(settings)).optimizer  # the defaults (K_S = 3, t_σ 0.5) unless --set
    strategy = build_strategy(
        "bo", acquisition, opt.seed_points, len(bounds), seed, opt.exploration_ratio, opt.incumbent
    )
    return _ax_loop(objective, bounds, budget, seed, strategy, noise_sd=HARTMANN_NOISE)


def ax_default(objective: Objective, bounds: Bounds, budget: int, seed: int) -> Run:
    return _ax_loop(objective, bounds, budget, seed)


def _ax_loop(
    objective: Objective,
    bounds: Bounds,
    budget: int,
    seed: int,
    strategy: GenerationStrategy | None = None,
    noise_sd: float | None = None,
) -> Run:
    """An Ax Client (its default strategy unless given one): ask, evaluate, tell ``budget`` times;
    the recommendation is ``get_best_parameterization``'s. This project's strategy refits its
    model on every trial first, as ``AxLoop.best_model`` does; Ax's default is left as the
    ``Client`` gives it, whose model has not seen the last trial."""
    from ax.api.client import Client  # Ax after allibot.optim, which mutes Ax's import-time banner
    from ax.api.configs import RangeParameterConfig

    client = Client(random_seed=seed)
    client.configure_experiment(
        parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=b) for n, b in bounds.items()]
    )
    client.configure_optimization(objective="y")
    if strategy is not None:
        client.set_generation_strategy(strategy)
    record = Recorder(objective)
    for _ in range(budget):
        ((index, params),) = client.get_next_trials(max_trials=1).items()
        value = record({n: params[n] for n in bounds})
        client.complete_trial(trial_index=index, raw_data={"y": value if noise_sd is None else (value, noise_sd)})
    if strategy is not None:  # this project's recommendation, as AxLoop.best_model makes it
        refit_current_node(strategy)
    best, *_ = client.get_best_parameterization()
    return {n: float(best[n]) for n in bounds}, record.observed


def _optuna(sampler: str, objective: Objective, bounds: Bounds, budget: int, seed: int) -> Run:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    record = Recorder(objective)
    study = optuna.create_study(
        direction="maximize",
        sampler=getattr(optuna.samplers, sampler)(seed=seed, n_startup_trials=INIT_POINTS),
    )
    study.optimize(lambda trial: record({n: trial.suggest_float(n, *b) for n, b in bounds.items()}), budget)
    return {n: float(v) for n, v in study.best_params.items()}, record.observed


def skopt_gp(objective: Objective, bounds: Bounds, budget: int, seed: int) -> Run:
    from skopt import gp_minimize

    record = Recorder(objective)
    result = gp_minimize(
        lambda x: -record(dict(zip(bounds, x, strict=True))),
        list(bounds.values()),
        n_calls=budget,
        n_initial_points=INIT_POINTS,
        random_state=seed,
    )
    return dict(zip(bounds, map(float, result.x), strict=True)), record.observed


def bayes_opt(objective: Objective, bounds: Bounds, budget: int, seed: int) -> Run:
    from bayes_opt import BayesianOptimization

    record = Recorder(objective)
    optimizer = BayesianOptimization(
        f=lambda **point: record(point), pbounds=bounds, random_state=seed, verbose=0, allow_duplicate_points=True
    )
    optimizer.maximize(init_points=INIT_POINTS, n_iter=budget - INIT_POINTS)
    return {n: float(optimizer.max["params"][n]) for n in bounds}, record.observed


def smac(objective: Objective, bounds: Bounds, budget: int, seed: int) -> Run:
    """SMAC3's BlackBoxFacade (a GP), ask and tell, minimising -value; its incumbent is the pick."""
    from ConfigSpace import ConfigurationSpace, Float
    from smac import BlackBoxFacade, Scenario
    from smac.runhistory.dataclasses import TrialValue

    space = ConfigurationSpace(seed=seed)
    space.add([Float(n, b) for n, b in bounds.items()])
    scenario = Scenario(space, output_directory=Path(tempfile.mkdtemp(dir=SCRATCH)), n_trials=budget, seed=seed)
    facade = BlackBoxFacade(
        scenario,
        target_function=lambda config, seed=0: 0.0,  # unused: evaluations go through ask and tell
        initial_design=BlackBoxFacade.get_initial_design(scenario, n_configs=INIT_POINTS),
        logging_level=logging.ERROR,
        overwrite=True,
    )
    record = Recorder(objective)
    for _ in range(budget):
        info = facade.ask()
        facade.tell(info, TrialValue(cost=-record({n: info.config[n] for n in bounds})))
    incumbent = facade.intensifier.get_incumbent()
    if incumbent is None:
        return record.best()
    return {n: float(incumbent[n]) for n in bounds}, record.observed


def sobol(objective: Objective, bounds: Bounds, budget: int, seed: int) -> Run:
    record = Recorder(objective)
    for point in scaled(qmc.Sobol(len(bounds), scramble=True, seed=seed).random(budget), bounds):
        record(point)
    return record.best()


def random_search(objective: Objective, bounds: Bounds, budget: int, seed: int) -> Run:
    record = Recorder(objective)
    for point in scaled(np.random.default_rng(seed).random((budget, len(bounds))), bounds):
        record(point)
    return record.best()


PEERS: dict[str, tuple[str | None, Adapter]] = {  # name -> (the module it needs, adapter)
    "ax_default": (None, ax_default),
    "optuna_tpe": ("optuna", partial(_optuna, "TPESampler")),
    "optuna_gp": ("optuna", partial(_optuna, "GPSampler")),
    "skopt_gp": ("skopt", skopt_gp),
    "bayes_opt": ("bayes_opt", bayes_opt),
    "smac": ("smac", smac),
    "sobol": (None, sobol),
    "random": (None, random_search),
}


def available(names: list[str], settings: tuple[str, ...] = ()) -> dict[str, Adapter]:
    """The adapters whose library imports; one line for each that does not."""
    out = {}
    for name in names:
        if name not in PEERS:  # one of this project's acquisitions, named with its --set overrides
            label = f"{name}[{','.join(s.removeprefix('optimizer.') for s in settings)}]" if settings else name
            out[label] = partial(project, acquisition=name, settings=settings)
            continue
        module, adapter = PEERS[name]
        try:
            if module:
                importlib.import_module(module)
        except Exception as exc:  # a missing or broken install: skip that peer only
            print(f"skip {name}: {module} does not import ({type(exc).__name__}); pip install -e .[bench]")
            continue
        out[name] = adapter
    return out


# ----------------------------------------------------------------------------- the race
@dataclass
class Outcome:
    true_value: float  # of the recommended point
    observed: list[float]  # every evaluation's observed value, in order
    distinct: int  # distinct points evaluated (3 decimals per coordinate)
    wall_s: float  # the optimization, confirmation excluded


def seed_globals(seed: int) -> None:
    """Some peers also draw from the global generators (SMAC's GP): make every race reproducible alone."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def race(task: Task, adapter: Adapter, bounds: Bounds, budget: int, seed: int, confirm: int) -> Outcome:
    seed_globals(seed)
    objective = task.objective(seed, confirm)
    try:
        start = time.perf_counter()
        recommended, observed = adapter(objective, bounds, budget, seed)
        wall = time.perf_counter() - start
        true = objective.true_value(recommended)
    finally:
        objective.close()
    distinct = len({tuple(round(o.point[n], 3) for n in bounds) for o in observed})
    return Outcome(true, [o.value for o in observed], distinct, wall)


def reference(task: Task, points: int) -> tuple[float, Point]:
    """The best mean speed of a scrambled Sobol sweep, 3 runs a point; cached per task and size.

    The cache is written after every point, so a sweep that was stopped goes on from its last
    point the next time (a point's runs depend only on the point and its index: the same sweep)."""
    path = CACHE_DIR / f"reference_{task.name}.json"
    cached = json.loads(path.read_text()) if path.exists() else {}
    if cached and cached["points"] != points:
        print(f"{path.name} holds {cached['points']} points, not {points}: sweeping again")
        cached = {}
    done = cached.get("done", points) if cached else 0  # a cache without "done" is a finished sweep
    best, best_point = (cached["best"], cached["params"]) if cached else (-math.inf, {})
    if done == points:
        return best, best_point
    if done:
        print(f"{task.name}: reference sweep goes on from point {done} of {points}")
    bounds = task.bounds()
    objective = SimulatorObjective(task.overrides or [], seed=0, confirm=1)
    start = time.perf_counter()
    CACHE_DIR.mkdir(exist_ok=True)
    try:
        unit = qmc.Sobol(len(bounds), scramble=True, seed=REFERENCE_SEED).random(points)
        for i, point in enumerate(scaled(unit, bounds)):
            if i < done:
                continue
            speed = objective.speed(point, objective.repeats, SWEEP_POINT + i)
            if speed > best:
                best, best_point = speed, point
            record = {"points": points, "repeats": objective.repeats, "best": best, "params": best_point}
            path.write_text(json.dumps(record if i + 1 == points else {**record, "done": i + 1}))
    finally:
        objective.close()
    print(f"{task.name}: reference sweep of {points} points took {time.perf_counter() - start:.0f} s (this part)")
    return best, best_point


def best_so_far(values: list[float], budget: int) -> list[float]:
    curve = list(np.maximum.accumulate(values)) if values else [0.0]
    return (curve + [curve[-1]] * budget)[:budget]


def median_quartiles(values: list[float]) -> tuple[float, float, float]:
    q25, q50, q75 = np.percentile(values, [25, 50, 75])
    return float(q50), float(q25), float(q75)


def plot(title: str, curves: dict[str, list[float]], path: Path) -> None:
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for method, curve in curves.items():
        ax.plot(range(1, len(curve) + 1), curve, marker=".", label=method)
    ax.set(xlabel="evaluations", ylabel="median best-so-far observed, % of optimum")
    ax.set_title(title, fontsize=9)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(exist_ok=True)
    fig.savefig(path, dpi=120)


def run_task(task: Task, adapters: dict[str, Adapter], args: argparse.Namespace) -> None:
    bounds = task.bounds()
    sweep = reference(task, args.reference_points) if task.overrides is not None else None
    outcomes: dict[str, list[Outcome]] = {}
    for method, adapter in adapters.items():
        for seed in range(args.seeds):
            outcome = race(task, adapter, bounds, args.evaluations, seed, args.confirm)
            outcomes.setdefault(method, []).append(outcome)
            print(
                f"  {task.name} {method:10s} seed {seed}: true value of its pick {outcome.true_value:.3f}"
                f"{' cm/s' if sweep else ''}, {outcome.wall_s:.1f} s",
                flush=True,
            )

    if sweep is None:
        optimum, note = HARTMANN_MAX, f"known maximum {HARTMANN_MAX}"
    else:
        confirmed = max(o.true_value for runs in outcomes.values() for o in runs)
        optimum = max(sweep[0], confirmed)
        which = "the sweep's best" if sweep[0] >= confirmed else "a method's confirmed value"
        note = (
            f"{optimum:.3f} cm/s, {which} ({args.reference_points}-point Sobol sweep {sweep[0]:.3f}, "
            f"best confirmed {confirmed:.3f})"
        )

    pct = 100.0 / optimum
    print(f"\n{task.name}: K_E = {args.evaluations}, {args.seeds} seed(s); true value of the recommended point,")
    print(f"% of the optimum = {note}")
    print(f"{'method':12s}{'median':>8s}{'q25':>8s}{'q75':>8s}{'distinct':>10s}{'wall s':>9s}")
    for method, runs in outcomes.items():
        median, q25, q75 = median_quartiles([pct * o.true_value for o in runs])
        distinct = statistics.median(o.distinct for o in runs)
        wall = statistics.median(o.wall_s for o in runs)
        print(f"{method:12s}{median:8.1f}{q25:8.1f}{q75:8.1f}{distinct:10.1f}{wall:9.1f}")
    project_methods = [m for m in outcomes if m not in PEERS]
    if project_methods and sweep is not None:
        print(
            f"note: {', '.join(project_methods)} also evaluated gait.params first (the baseline, outside K_E, "
            "not counted above); its wall time includes it and MLflow tracking."
        )
    elif project_methods:
        print(
            f"note: {', '.join(project_methods)} ran this project's generation strategy through the Ax Client "
            "directly: no baseline (its Sobol node then draws K_S + 1 points, the +1 meant for the baseline)."
        )
    curves = {
        m: list(pct * np.median([best_so_far(o.observed, args.evaluations) for o in runs], axis=0))
        for m, runs in outcomes.items()
    }
    path = OUT_DIR / f"peers_{task.name}.png"
    plot(f"{task.name}, K_E = {args.evaluations}, {args.seeds} seed(s)\noptimum: {note}", curves, path)
    print(f"plot: {path.relative_to(HERE.parent)}\n")


def quiet() -> None:
    """The peers' and Ax's logging and warnings off: this script's lines are the output."""
    logging.disable(logging.WARNING)  # Ax's "model fit is poor", MLflow, SMAC, Optuna, dask
    warnings.filterwarnings("ignore")  # skopt's repeated points, Sobol's 2^m balance, sklearn/GPyTorch fits


def comma_list(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=comma_list, default=list(TASKS), help="comma list: " + ", ".join(TASKS))
    parser.add_argument("--methods", type=comma_list, default=None, help="comma list; default all")
    parser.add_argument(
        "--acquisitions", type=comma_list, default=[], help="more of this project's: " + ", ".join(ACQUISITIONS)
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override this project's config (repeatable)",
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--evaluations", type=int, default=15, help="K_E, every method's budget")
    parser.add_argument("--confirm", type=int, default=3, help="fresh runs of the recommended point")
    parser.add_argument("--reference-points", type=int, default=256)
    args = parser.parse_args()

    project_methods = list(dict.fromkeys(["ei_plus", *args.acquisitions]))
    everything = project_methods + list(PEERS)
    methods = args.methods or everything
    unknown = [m for m in methods if m not in everything and m not in ACQUISITIONS]
    unknown += [a for a in args.acquisitions if a not in ACQUISITIONS]
    if unknown:
        parser.error(f"unknown method or acquisition: {', '.join(unknown)}; methods: {', '.join(everything)}")
    if bad := [t for t in args.tasks if t not in TASKS]:
        parser.error(f"unknown task: {', '.join(bad)}; tasks: {', '.join(TASKS)}")
    if args.evaluations <= INIT_POINTS:
        parser.error(f"--evaluations must exceed the {INIT_POINTS} initial points")

    quiet()
    adapters = available(methods, tuple(args.set))
    for name in args.tasks:
        run_task(TASKS[name], adapters, args)


if __name__ == "__main__":
    main()
