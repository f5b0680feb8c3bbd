"""Peers race: this project's Bayesian optimization against other BO libraries, same objectives, same budget.

    pip install -e .[bench]            # the peers: Optuna, scikit-optimize, bayesian-optimization, SMAC3
    python benchmarks/bench_peers.py [--tasks thesis3d,gait5d,hartmann6] [--methods ei_plus,optuna_gp,...]
        [--acquisitions nei,ucb] [--set optimizer.seed_points=5 ...] [--seeds 10] [--evaluations 15]
        [--confirm 3] [--baseline-in-budget] [--runs-per-evaluation N]
        [--reference-points 256] [--reference-local 50] [--reference-recheck 20]

What it measures: for every task, method and seed, one optimization of K_E evaluations,
then the TRUE value of the point the method recommends (its own pick: the model's best for
Ax, the best observation for most peers), as a percentage of the task's fixed optimum. On the
simulator tasks an evaluation is the mean speed of ``--runs-per-evaluation`` runs through
``Experiment.evaluate_point`` (a run that fails counts 0; default the config's
``optimizer.repeats``, 3, for this project and the peers alike), and the true value is the
mean of ``--confirm`` fresh runs at the recommended point. On ``hartmann3`` and
``hartmann6`` (noisy Hartmann-3 and Hartmann-6, sigma 0.1) an evaluation is one noisy draw
whatever ``--runs-per-evaluation`` says, the true value is the noise-free function and the
optimum its known maximum (3.86278, 3.32237).

Two protocols, one per invocation; the table says which it printed:

- default (issue 32's race): this project's methods evaluate the hand-tuned baseline
  (``gait.params``) first, outside K_E, as ``run_optimize`` does (K_E + 1 evaluations); the
  peers start from nothing and spend K_E. The project's curve and "distinct" leave the baseline
  out. On the Hartmann tasks no method has a baseline under this protocol.
- ``--baseline-in-budget`` (a user with a robot, issue 29): the baseline is evaluation 1 of K_E
  for every method. This project's run gets ``optimizer.max_evaluations`` = K_E - 1 (its
  trials after the baseline; its Sobol node still draws K_S points, the baseline counting as
  one more trial with data); each peer is handed the baseline's point as its first
  evaluation (Optuna ``enqueue_trial``, skopt ``x0``, bayes_opt a lazy ``probe``, SMAC an
  initial-design config moved to the front, Ax ``attach_baseline``, Sobol and random
  evaluate it first), then its ``INIT_POINTS`` initial points and its model. The baseline is
  the gait's ``params`` at the tuned names (gait5d: A_K 20, A_B 20, T 4.5, body_phase
  -0.0833, phase_lag 0); on a Hartmann task, which has none, the box's centre. Every method's
  baseline evaluation uses the same runs (point index 0, the project's baseline's).
  With ``--runs-per-evaluation 1`` this is issue 29's protocol.

The optimum of a simulator task is fixed, whatever methods are raced: a dense search
(``peers_cache.dense_search``) over the task's search space with the config's seed 0:
``--reference-points`` scrambled Sobol points of 3 runs each, then a bounded Nelder-Mead
search from each of the 3 best (``--reference-local`` evaluations each, every candidate
measured by the same 5 runs, so the search sees a deterministic function), then each
search's best point rechecked with ``--reference-recheck`` fresh runs (the same runs for the
three); the optimum is the best rechecked mean and its point. A method whose true value
beats it scores over 100 % and the race prints a warning: the search was not dense enough
(or that method's ``--confirm`` runs were lucky). The search is cached in
``benchmarks/.cache/optimum_<task>_<objective key>_<settings>.json``, saved after every
evaluation (a stopped search goes on where it stopped). The objective key
(``peers_cache.objective_key``) is the SHA-256 of the task's resolved config
(``load_config(overrides)`` as a container, less the sections that do not change what a run
measures: mode, seed, resume, tracking, calibrate, evaluate and the optimizer's settings but
``max_retries``) together with a fingerprint: the speeds of one run (seed 0, fixed point
indices) at three probe points, the box's centre and the points at 1/4 and 3/4 of its
diagonal. A change to the physics changes the fingerprint, so the key, and the optimum is
searched again; a new commit that changes neither reuses it.

Every finished run (task, protocol, method, seed) is saved as it ends, in
``benchmarks/.cache/runs/<task>/<method>-<key>.json`` (recommended point, every
observation, true value, wall and optimizer seconds), named by the digest of its key: the
objective key, the method and its options (``--set``), the seed, K_E, ``--confirm``, the
protocol (baseline in or out, runs per evaluation), the source of its adapter, of the
objectives and the recorder, and the peer library's version; for this project's methods
also the digest of the ``allibot`` package's source and of its resolved optimizer config.
A rerun of the same command reuses the finished runs and runs only the missing ones, so a
stopped race goes on from its last finished run (the one it was in starts again); a change
to allibot re-runs this project's methods only, and the peers' results are reused.

Tasks: ``thesis3d`` (the default config: trot, rough floor 0 deg, A_K, A_B, T), ``gait5d``
(``experiment=gait5d``: body_phase and phase_lag too), ``gait5d_slip`` (the same on the
slippery floor), ``gait5d_pybullet`` (the same on PyBullet, the noisier engine), ``swim``
(``terrain=water gait=anguilliform``: A_B and T), ``hartmann3``, ``hartmann6``.
Methods: ``ei_plus`` (this project's default, ``run_optimize`` end to end with its confirmation
off, the race measures its own; on a Hartmann task its generation strategy through the Ax Client;
``--set optimizer=matlab`` races the thesis's settings exactly) and
any other acquisition of this project given with ``--acquisitions`` (``--set`` overrides this
project's config for all of them, e.g. ``optimizer.seed_points=5``: a variant to race);
``ax_default`` (Ax's own generation strategy); ``optuna_tpe``, ``optuna_gp``, ``skopt_gp``,
``bayes_opt``, ``smac`` (BlackBoxFacade, a GP; told the objective is noisy, it evaluates its
incumbent again, so it visits fewer distinct points); ``sobol``; ``random``. The model-based
peers start from ``INIT_POINTS`` = 3 initial points, this project's K_S (their defaults, 5
to 10, would spend most of a budget of 15 on them); Ax's default keeps its own. Seeded
throughout (Optuna's TPE and bayes_opt draw the same initial points for a seed); SMAC's
choices also follow Python's hash seed: run with PYTHONHASHSEED=0 to reproduce them.

Prints per task and method the median and quartiles of the percentage over seeds, the
median number of distinct points evaluated, the median wall time of an optimization and
the optimizer's own seconds per suggestion ("opt s/sugg": for the peers, the wall time less
the time spent in the objective, over the points the method chose; for this project's
methods, the time spent inside its ``AxLoop``: building it, telling Ax each point, choosing
each trial and the model's final recommendation, its MLflow tracking and record left out),
and plots the median best-so-far observed value per evaluation in benchmarks/out/
(``peers_<task>.png`` for the default protocol, ``peers_<task>_<in|out>-budget_r<N>.png``
for another).

How long, measured in smoke runs on the 2-core development machine (not a whole race): one
simulated run took 0.35 s (gait5d, MuJoCo, 3 workers, beside one other benchmark) and 0.7 to
1.3 s beside a test suite. The optimum's search takes at most 256 x 3 + 3 x (50 + d) x 5 +
3 x 20 runs (1,623 for thesis3d, 1,653 for gait5d): 10 to 20 min per simulator task, once.
A method's run costs its evaluations' runs (K_E times the runs per evaluation, the
baseline's too, and ``--confirm``) and its optimizer's own time: one gait5d seed at K_E = 15,
the baseline inside, 1 run per evaluation, beside a test suite (load average 4-6), took 24 s
for this project (1.1 s of its own per suggestion; its ``run_optimize`` also writes MLflow,
its record and figures) and 18 s for Optuna's GP (0.5 s per suggestion). A rerun whose runs
are all saved took 17 s (thesis3d, 3 methods: imports, configs and the fingerprint's 3 runs).
"""

from __future__ import annotations

import argparse
import atexit
import functools
import importlib
import importlib.metadata
import inspect
import logging
import random
import shutil
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np
import torch
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from omegaconf import OmegaConf
from scipy.stats import qmc

import allibot
from allibot.config import load_config
from allibot.core.progress import Progress
from allibot.env.experiment import Experiment
from allibot.optim.ax_private import refit_current_node
from allibot.optim.run import run_optimize
from allibot.optim.strategy import ACQUISITIONS, build_strategy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers_cache import (  # noqa: E402  (beside this script, which is not a package)
    PROBE_POINT,
    RunStore,
    SearchSettings,
    dense_search,
    digest,
    objective_key,
    probe_points,
    read_json,
    source_digest,
)

if TYPE_CHECKING:
    from ax.generation_strategy.generation_strategy import GenerationStrategy

HERE = Path(__file__).resolve().parent
CACHE_DIR = HERE / ".cache"
RUNS = RunStore(CACHE_DIR / "runs")
OUT_DIR = HERE / "out"
SCRATCH = Path(tempfile.mkdtemp(prefix="bench_peers-"))  # run dirs and the MLflow store of ei_plus runs
atexit.register(shutil.rmtree, SCRATCH, ignore_errors=True)

INIT_POINTS = 3  # the model-based peers' initial design, this project's K_S
HARTMANN_NOISE = 0.1
CONFIRM_POINT = 10_000  # point index of the confirmation runs: 10_000 + seed
RUN_FORMAT = 2  # a saved run's layout and meaning; bump it to re-run everything

Point = dict[str, float]
Bounds = dict[str, tuple[float, float]]


class Observation(NamedTuple):
    point: Point
    value: float


class Objective(Protocol):
    """One task for one method and seed: noisy observations, and the true value of a point."""

    overrides: list[str] | None  # the config overrides of a simulator task (seed included); None otherwise
    repeats: int  # runs averaged per evaluation
    seconds: float  # spent in evaluations so far

    def __call__(self, point: Point) -> float: ...

    def true_value(self, point: Point) -> float: ...

    def close(self) -> None: ...


class Run(NamedTuple):
    recommended: Point
    observed: list[Observation]  # every evaluation, in order
    optimizer_s: float | None = None  # the optimizer's own time, when the adapter measured it


Adapter = Callable[[Objective, Bounds, int, int, Point | None], Run]  # (objective, bounds, budget, seed, baseline)


# ----------------------------------------------------------------------------- objectives
class SimulatorObjective:
    """The gait's mean speed (cm/s) over ``runs`` runs; a point whose runs all failed is 0.

    Evaluation k (0, 1, ...) runs at point index ``first + k``: 0 is the project's baseline, so
    a peer handed the baseline first (``first`` 0) measures it with the same runs."""

    def __init__(self, overrides: list[str], seed: int, confirm: int, runs: int, first: int = 1) -> None:
        self.overrides = [*overrides, f"seed={seed}"]
        self.experiment = Experiment.of(load_config(self.overrides))
        self.repeats, self.seed, self.confirm, self.index, self.seconds = runs, seed, confirm, first, 0.0

    def speed(self, point: Point, repeats: int, index: int) -> float:
        result = self.experiment.evaluate_point(self.experiment.params_with(point), repeats, point=index)
        speed = result.mean_speed_cm_s
        return 0.0 if speed is None else speed

    def __call__(self, point: Point) -> float:
        start = time.perf_counter()
        value = self.speed(point, self.repeats, self.index)
        self.index += 1
        self.seconds += time.perf_counter() - start
        return value

    def true_value(self, point: Point) -> float:
        return self.speed(point, self.confirm, CONFIRM_POINT + self.seed)

    def close(self) -> None:
        self.experiment.close()


@dataclass(frozen=True)
class Hartmann:
    """A Hartmann function on the unit box of ``x1`` .. ``xd``, negated to be maximised:
    sum_i alpha_i exp(-sum_j A_ij (x_j - P_ij)^2), whose largest value is ``maximum``."""

    a: tuple[tuple[float, ...], ...]
    p: tuple[tuple[float, ...], ...]
    maximum: float
    alpha: tuple[float, ...] = (1.0, 1.2, 3.0, 3.2)

    @property
    def names(self) -> list[str]:
        return [f"x{j}" for j in range(1, len(self.a[0]) + 1)]

    def __call__(self, point: Point) -> float:
        x = np.array([point[n] for n in self.names])
        exponents = np.sum(np.array(self.a) * (x - np.array(self.p)) ** 2, axis=1)
        return float(np.array(self.alpha) @ np.exp(-exponents))


HARTMANN3 = Hartmann(  # largest at (0.114614, 0.555649, 0.852547)
    a=((3.0, 10, 30), (0.1, 10, 35), (3.0, 10, 30), (0.1, 10, 35)),
    p=tuple(
        tuple(v * 1e-4 for v in row)
        for row in ((3689, 1170, 2673), (4699, 4387, 7470), (1091, 8732, 5547), (381, 5743, 8828))
    ),
    maximum=3.86278,
)
HARTMANN6 = Hartmann(  # largest at (0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573)
    a=(
        (10, 3, 17, 3.5, 1.7, 8),
        (0.05, 10, 17, 0.1, 8, 14),
        (3, 3.5, 1.7, 10, 17, 8),
        (17, 8, 0.05, 10, 0.1, 14),
    ),
    p=tuple(
        tuple(v * 1e-4 for v in row)
        for row in (
            (1312, 1696, 5569, 124, 8283, 5886),
            (2329, 4135, 8307, 3736, 1004, 9991),
            (2348, 1451, 3522, 2883, 3047, 6650),
            (4047, 8828, 8732, 5743, 1091, 381),
        )
    ),
    maximum=3.32237,
)


class HartmannObjective:
    overrides = None
    repeats = 1  # one noisy draw per evaluation

    def __init__(self, function: Hartmann, seed: int) -> None:
        self.function = function
        self.rng = np.random.default_rng(seed)
        self.seconds = 0.0

    def __call__(self, point: Point) -> float:
        return self.function(point) + float(self.rng.normal(0.0, HARTMANN_NOISE))

    def true_value(self, point: Point) -> float:
        return self.function(point)

    def close(self) -> None:
        pass


def scaled(unit: np.ndarray, bounds: Bounds) -> list[Point]:
    lo, hi = np.array(list(bounds.values())).T
    return [dict(zip(bounds, map(float, lo + u * (hi - lo)), strict=True)) for u in np.atleast_2d(unit)]


@dataclass(frozen=True)
class Task:
    name: str
    overrides: list[str] = field(default_factory=list)  # a simulator task's config overrides
    function: Hartmann | None = None  # a synthetic task's function, instead of the simulator

    @property
    def simulated(self) -> bool:
        return self.function is None

    def bounds(self) -> Bounds:
        if self.function is not None:
            return {n: (0.0, 1.0) for n in self.function.names}
        space = load_config(self.overrides).gait.search_space
        return {name: (float(lo), float(hi)) for name, (lo, hi) in space.items()}

    def baseline(self) -> Point:
        """The hand-tuned gait at the tuned names (``gait.params``); a Hartmann task's: the box's centre."""
        if not self.simulated:
            return {n: 0.5 for n in self.bounds()}
        params = load_config(self.overrides).gait.params
        return {n: float(params[n]) for n in self.bounds()}

    def runs(self, asked: int | None) -> int:
        """Runs per evaluation: ``asked``, else the config's ``optimizer.repeats``; a Hartmann task's one draw."""
        if not self.simulated:
            return 1
        return asked if asked is not None else load_config(self.overrides).optimizer.repeats

    def objective(self, seed: int, confirm: int, runs: int, first: int) -> Objective:
        if self.function is not None:
            return HartmannObjective(self.function, seed)
        return SimulatorObjective(self.overrides, seed, confirm, runs, first)

    @functools.cached_property
    def key(self) -> str:
        """The objective's key (``peers_cache.objective_key``): config and fingerprint."""
        dims = len(self.bounds())
        if self.function is not None:
            values = [self.function(p) for u in probe_points(dims) for p in scaled(u, self.bounds())]
            return digest({"task": self.name, "noise": HARTMANN_NOISE, "fingerprint": values})
        config = OmegaConf.to_container(OmegaConf.structured(load_config(self.overrides)), resolve=True)
        probe = SimulatorObjective(self.overrides, seed=0, confirm=1, runs=1)
        try:
            fingerprint = [
                round(probe.speed(point, 1, PROBE_POINT + j), 6)
                for j, point in enumerate(p for u in probe_points(dims) for p in scaled(u, self.bounds()))
            ]
        finally:
            probe.close()
        return objective_key(config, fingerprint)


TASKS = {
    "thesis3d": Task("thesis3d", []),
    "gait5d": Task("gait5d", ["experiment=gait5d"]),
    "gait5d_slip": Task("gait5d_slip", ["experiment=gait5d", "terrain=slip"]),
    "gait5d_pybullet": Task("gait5d_pybullet", ["experiment=gait5d", "backend=pybullet"]),
    "swim": Task("swim", ["terrain=water", "gait=anguilliform"]),
    "hartmann3": Task("hartmann3", function=HARTMANN3),
    "hartmann6": Task("hartmann6", function=HARTMANN6),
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

    def best(self, optimizer_s: float | None = None) -> Run:
        return Run(max(self.observed, key=lambda o: o.value).point, self.observed, optimizer_s)


class AxClock:
    """Seconds spent inside this project's ``AxLoop`` while it is entered: building it, telling Ax
    each point, choosing each trial and the model's recommendation (the optimizer's own time; the
    procedure's measuring, record, MLflow tracking and figures left out)."""

    TIMED = ("__init__", "attach_baseline", "next_trial", "tell", "best_model")

    def __enter__(self) -> AxClock:
        from allibot.optim.ax_loop import AxLoop

        self.seconds, self._depth = 0.0, 0
        self._saved = {name: AxLoop.__dict__[name] for name in self.TIMED}
        for name, method in self._saved.items():
            setattr(AxLoop, name, self._timed(method))
        return self

    def _timed(self, method: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(method)
        def timed(*args: Any, **kwargs: Any) -> Any:
            if self._depth:  # attach_baseline calls tell: count once
                return method(*args, **kwargs)
            self._depth += 1
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start
                self._depth -= 1

        return timed

    def __exit__(self, *exc: object) -> None:
        from allibot.optim.ax_loop import AxLoop

        for name, method in self._saved.items():
            setattr(AxLoop, name, method)


def project(
    objective: Objective,
    bounds: Bounds,
    budget: int,
    seed: int,
    baseline: Point | None,
    acquisition: str = "ei_plus",
    settings: tuple[str, ...] = (),
) -> Run:
    """This project's optimizer: ``run_optimize`` as the CLI runs it; on a Hartmann task, its strategy in Ax.

    ``baseline`` given: the baseline is evaluation 1 of ``budget`` (``optimizer.max_evaluations``
    is ``budget`` - 1); None: it is measured first, outside the budget, as the CLI does.
    ``settings``: config overrides (``--set``) on top of the task's."""
    if objective.overrides is None:
        return _project_strategy(objective, bounds, budget, seed, baseline, acquisition, settings)
    in_budget = baseline is not None
    run_dir = Path(tempfile.mkdtemp(dir=SCRATCH))
    cfg = load_config(
        [
            *objective.overrides,
            f"optimizer.acquisition={acquisition}",
            f"optimizer.max_evaluations={budget - in_budget}",
            f"optimizer.repeats={objective.repeats}",
            "optimizer.confirm_repeats=0",  # the race measures the true value itself
            f"tracking.uri=sqlite:///{SCRATCH / 'mlflow.db'}",
            *settings,
        ]
    )
    with AxClock() as clock:
        result = run_optimize(cfg, run_dir, progress=Quiet())
    # The model's pick once the record has one; the best trial; the baseline if every trial failed.
    best = getattr(result, "best_model", None) or result.best or result.baseline.measurement
    measured = ([result.baseline.measurement] if in_budget else []) + [t.measurement for t in result.trials]
    observed = [Observation({n: p.params[n] for n in bounds}, p.mean_speed_cm_s or 0.0) for p in measured]
    return Run({n: float(best.params[n]) for n in bounds}, observed, clock.seconds)


def _project_strategy(
    objective: Objective,
    bounds: Bounds,
    budget: int,
    seed: int,
    baseline: Point | None,
    acquisition: str,
    settings: tuple[str, ...],
) -> Run:
    opt = load_config(list(settings)).optimizer  # the defaults (K_S = 3, t_σ 0.5) unless --set
    strategy = build_strategy(
        "bo", acquisition, opt.seed_points, len(bounds), seed, opt.exploration_ratio, opt.incumbent
    )
    return _ax_loop(objective, bounds, budget, seed, baseline, strategy, noise_sd=HARTMANN_NOISE)


def ax_default(objective: Objective, bounds: Bounds, budget: int, seed: int, baseline: Point | None) -> Run:
    return _ax_loop(objective, bounds, budget, seed, baseline)


def _ax_loop(
    objective: Objective,
    bounds: Bounds,
    budget: int,
    seed: int,
    baseline: Point | None,
    strategy: GenerationStrategy | None = None,
    noise_sd: float | None = None,
) -> Run:
    """An Ax Client (its default strategy unless given one): the baseline attached first if given
    (``attach_baseline``, as ``AxLoop`` does), then ask, evaluate, tell until ``budget`` evaluations;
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

    def tell(index: int, value: float) -> None:
        client.complete_trial(trial_index=index, raw_data={"y": value if noise_sd is None else (value, noise_sd)})

    if baseline is not None:
        tell(client.attach_baseline(parameters=dict(baseline)), record(baseline))
    while len(record.observed) < budget:
        ((index, params),) = client.get_next_trials(max_trials=1).items()
        tell(index, record({n: params[n] for n in bounds}))
    if strategy is not None:  # this project's recommendation, as AxLoop.best_model makes it
        refit_current_node(strategy)
    best, *_ = client.get_best_parameterization()
    return Run({n: float(best[n]) for n in bounds}, record.observed)


def _optuna(
    sampler: str, objective: Objective, bounds: Bounds, budget: int, seed: int, baseline: Point | None
) -> Run:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    record = Recorder(objective)
    startup = INIT_POINTS + (baseline is not None)  # the baseline is a completed trial: 3 more initial points
    study = optuna.create_study(
        direction="maximize",
        sampler=getattr(optuna.samplers, sampler)(seed=seed, n_startup_trials=startup),
    )
    if baseline is not None:
        study.enqueue_trial(dict(baseline))
    study.optimize(lambda trial: record({n: trial.suggest_float(n, *b) for n, b in bounds.items()}), budget)
    return Run({n: float(v) for n, v in study.best_params.items()}, record.observed)


def skopt_gp(objective: Objective, bounds: Bounds, budget: int, seed: int, baseline: Point | None) -> Run:
    from skopt import gp_minimize

    record = Recorder(objective)
    result = gp_minimize(
        lambda x: -record(dict(zip(bounds, x, strict=True))),
        list(bounds.values()),
        n_calls=budget,  # x0's evaluation included
        n_initial_points=INIT_POINTS,  # random points after x0's
        x0=None if baseline is None else [[baseline[n] for n in bounds]],
        random_state=seed,
    )
    return Run(dict(zip(bounds, map(float, result.x), strict=True)), record.observed)


def bayes_opt(objective: Objective, bounds: Bounds, budget: int, seed: int, baseline: Point | None) -> Run:
    from bayes_opt import BayesianOptimization

    record = Recorder(objective)
    optimizer = BayesianOptimization(
        f=lambda **point: record(point), pbounds=bounds, random_state=seed, verbose=0, allow_duplicate_points=True
    )
    if baseline is not None:
        optimizer.probe(params=dict(baseline), lazy=True)  # queued before the random initial points
    optimizer.maximize(init_points=INIT_POINTS, n_iter=budget - INIT_POINTS - (baseline is not None))
    return Run({n: float(optimizer.max["params"][n]) for n in bounds}, record.observed)


def smac(objective: Objective, bounds: Bounds, budget: int, seed: int, baseline: Point | None) -> Run:
    """SMAC3's BlackBoxFacade (a GP), ask and tell, minimising -value; its incumbent is the pick.
    The baseline is an additional initial-design config, moved before the Sobol ones."""
    from ConfigSpace import Configuration, ConfigurationSpace, Float
    from smac import BlackBoxFacade, Scenario
    from smac.runhistory.dataclasses import TrialValue

    space = ConfigurationSpace(seed=seed)
    space.add([Float(n, b) for n, b in bounds.items()])
    scenario = Scenario(space, output_directory=Path(tempfile.mkdtemp(dir=SCRATCH)), n_trials=budget, seed=seed)
    extra = [] if baseline is None else [Configuration(space, values=dict(baseline))]
    design = BlackBoxFacade.get_initial_design(scenario, n_configs=INIT_POINTS, additional_configs=list(extra))
    if extra:
        select = design.select_configurations  # SMAC puts additional configs after its own
        design.select_configurations = lambda: extra + [c for c in select() if c not in extra]
    facade = BlackBoxFacade(
        scenario,
        target_function=lambda config, seed=0: 0.0,  # unused: evaluations go through ask and tell
        initial_design=design,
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
    return Run({n: float(incumbent[n]) for n in bounds}, record.observed)


def _first(record: Recorder, baseline: Point | None) -> int:
    """The baseline evaluated first if given; how many evaluations that leaves."""
    if baseline is not None:
        record(baseline)
    return len(record.observed)


def sobol(objective: Objective, bounds: Bounds, budget: int, seed: int, baseline: Point | None) -> Run:
    record = Recorder(objective)
    used = _first(record, baseline)
    for point in scaled(qmc.Sobol(len(bounds), scramble=True, seed=seed).random(budget - used), bounds):
        record(point)
    return record.best()


def random_search(objective: Objective, bounds: Bounds, budget: int, seed: int, baseline: Point | None) -> Run:
    record = Recorder(objective)
    used = _first(record, baseline)
    for point in scaled(np.random.default_rng(seed).random((budget - used, len(bounds))), bounds):
        record(point)
    return record.best()


@dataclass(frozen=True)
class Peer:
    module: str | None  # the module it needs, None: Ax, scipy, numpy
    adapter: Adapter
    dists: tuple[str, ...]  # the distributions whose version is part of its runs' key
    helpers: tuple[Callable[..., Any], ...] = ()  # more code its runs depend on (their source in the key)


PEERS: dict[str, Peer] = {
    "ax_default": Peer(None, ax_default, ("ax-platform", "botorch"), (_ax_loop,)),
    "optuna_tpe": Peer("optuna", functools.partial(_optuna, "TPESampler"), ("optuna",)),
    "optuna_gp": Peer("optuna", functools.partial(_optuna, "GPSampler"), ("optuna", "torch")),
    "skopt_gp": Peer("skopt", skopt_gp, ("scikit-optimize", "scikit-learn")),
    "bayes_opt": Peer("bayes_opt", bayes_opt, ("bayesian-optimization", "scikit-learn")),
    "smac": Peer("smac", smac, ("smac", "ConfigSpace")),
    "sobol": Peer(None, sobol, ("scipy",), (_first,)),
    "random": Peer(None, random_search, ("numpy",), (_first,)),
}
PROJECT_DISTS = ("ax-platform", "botorch", "gpytorch", "torch")
# The code every run depends on: the objectives, the recorder and the harness's format.
HARNESS = (SimulatorObjective, HartmannObjective, Recorder, scaled)


@dataclass(frozen=True)
class Method:
    label: str
    adapter: Adapter
    code: str  # the digest of what decides its points (sources, versions, options)
    settings: tuple[str, ...] = ()  # this project's: --set overrides
    project: bool = False


def _source(*objects: Any) -> str:
    return digest([inspect.getsource(getattr(o, "func", o)) for o in objects])


def _versions(dists: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for name in dists:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


@functools.cache
def harness_source() -> str:
    return _source(*HARNESS)


@functools.cache
def allibot_source() -> str:
    return source_digest(Path(allibot.__file__).resolve().parent)


def available(names: list[str], settings: tuple[str, ...] = ()) -> dict[str, Method]:
    """The methods whose library imports; one line for each that does not."""
    out = {}
    for name in names:
        if name not in PEERS:  # one of this project's acquisitions, named with its --set overrides
            label = f"{name}[{','.join(s.removeprefix('optimizer.') for s in settings)}]" if settings else name
            code = digest(
                {
                    "allibot": allibot_source(),
                    "adapter": _source(project, _project_strategy, _ax_loop, AxClock),
                    "versions": _versions(PROJECT_DISTS),
                    "acquisition": name,
                    "settings": list(settings),
                }
            )
            adapter = functools.partial(project, acquisition=name, settings=settings)
            out[label] = Method(label, adapter, code, settings, project=True)
            continue
        peer = PEERS[name]
        try:
            if peer.module:
                importlib.import_module(peer.module)
        except Exception as exc:  # a missing or broken install: skip that peer only
            print(f"skip {name}: {peer.module} does not import ({type(exc).__name__}); pip install -e .[bench]")
            continue
        code = digest({"adapter": _source(peer.adapter, *peer.helpers), "versions": _versions(peer.dists)})
        out[name] = Method(name, peer.adapter, code)
    return out


# ----------------------------------------------------------------------------- the race
@dataclass(frozen=True)
class RaceProtocol:
    baseline_in_budget: bool
    runs: int | None  # --runs-per-evaluation; None: the config's optimizer.repeats


@dataclass
class Outcome:
    recommended: Point
    true_value: float  # of the recommended point
    observed: list[Observation]  # every evaluation, in order
    wall_s: float  # the optimization, the true value's runs excluded
    optimizer_s: float  # the optimizer's own part of it
    suggestions: int  # points the method chose (the baseline left out)
    cached: bool = field(default=False, compare=False)

    @property
    def values(self) -> list[float]:
        return [o.value for o in self.observed]

    def distinct(self, bounds: Bounds) -> int:
        """Distinct points evaluated (3 decimals per coordinate)."""
        return len({tuple(round(o.point[n], 3) for n in bounds) for o in self.observed})

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("cached")
        out["observed"] = [{"point": o.point, "value": o.value} for o in self.observed]
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Outcome:
        observed = [Observation(dict(o["point"]), float(o["value"])) for o in data["observed"]]
        return cls(**{**data, "observed": observed, "cached": True})


def seed_globals(seed: int) -> None:
    """Some peers also draw from the global generators (SMAC's GP): make every race reproducible alone."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def run_key(
    task: Task, method: Method, protocol: RaceProtocol, budget: int, seed: int, confirm: int
) -> dict[str, Any]:
    """What a finished run's result depends on (``RunStore``'s key)."""
    key: dict[str, Any] = {
        "format": RUN_FORMAT,
        "task": task.name,
        "objective": task.key,
        "method": method.label,
        "code": method.code,
        "harness": harness_source(),
        "seed": seed,
        "evaluations": budget,
        "confirm": confirm if task.simulated else None,
        "baseline_in_budget": protocol.baseline_in_budget,
        "runs_per_evaluation": task.runs(protocol.runs),
    }
    if method.project:  # this project's resolved optimizer config, --set included
        config = load_config([*task.overrides, *method.settings])
        key["optimizer"] = digest(OmegaConf.to_container(OmegaConf.structured(config.optimizer), resolve=True))
    return key


def close_to(a: Point, b: Point) -> bool:
    return all(abs(a[n] - b[n]) <= 1e-9 * max(1.0, abs(b[n])) for n in b)


def race(task: Task, method: Method, protocol: RaceProtocol, budget: int, seed: int, confirm: int) -> Outcome:
    """One optimization and its true value; a finished one is read back from ``RUNS``."""
    key = run_key(task, method, protocol, budget, seed, confirm)
    label = f"{task.name}/{method.label}-seed{seed}"
    if (stored := RUNS.get(label, key)) is not None:
        return Outcome.from_json(stored)
    bounds = task.bounds()
    baseline = task.baseline() if protocol.baseline_in_budget else None
    seed_globals(seed)
    objective = task.objective(seed, confirm, task.runs(protocol.runs), first=0 if baseline is not None else 1)
    try:
        start = time.perf_counter()
        run = method.adapter(objective, bounds, budget, seed, baseline)
        wall = time.perf_counter() - start
        true = objective.true_value(run.recommended)
    finally:
        objective.close()
    if len(run.observed) != budget:
        raise RuntimeError(f"{method.label} evaluated {len(run.observed)} points, not K_E = {budget}")
    if baseline is not None and not close_to(run.observed[0].point, baseline):
        raise RuntimeError(
            f"{method.label}'s first evaluation {run.observed[0].point} is not the baseline {baseline}"
        )
    optimizer_s = run.optimizer_s if run.optimizer_s is not None else max(0.0, wall - objective.seconds)
    outcome = Outcome(run.recommended, true, run.observed, wall, optimizer_s, budget - (baseline is not None))
    RUNS.put(label, key, outcome.to_json())
    return outcome


def search_settings(args: argparse.Namespace) -> SearchSettings:
    return SearchSettings(points=args.reference_points, local=args.reference_local, recheck=args.reference_recheck)


def optimum(task: Task, settings: SearchSettings) -> tuple[float, str]:
    """The task's fixed optimum and a line saying what it is (a Hartmann task: its known maximum)."""
    if task.function is not None:
        return task.function.maximum, f"known maximum {task.function.maximum}"
    bounds = task.bounds()
    path = CACHE_DIR / f"optimum_{task.name}_{task.key[:12]}_{digest(asdict(settings))[:8]}.json"
    state = read_json(path)
    if not isinstance(state, dict) or state.get("settings") != asdict(settings) or "optimum" not in state:
        print(f"{task.name}: searching its optimum, at most {settings.runs(len(bounds))} runs ({path.name})")
        start = time.perf_counter()
        searcher = SimulatorObjective(task.overrides, seed=0, confirm=1, runs=1)
        try:
            state = dense_search(
                lambda u, runs, index: searcher.speed(scaled(u, bounds)[0], runs, index),
                len(bounds),
                path,
                settings,
                log=lambda line: print(line, flush=True),
            )
        finally:
            searcher.close()
        print(f"{task.name}: optimum search took {time.perf_counter() - start:.0f} s (this part)")
    best = state["optimum"]
    point = scaled(np.array(best["unit"]), bounds)[0]
    where = ", ".join(f"{n} {v:.3g}" for n, v in point.items())
    note = (
        f"{best['value']:.3f} cm/s at {where} (dense search: {settings.points} Sobol points x "
        f"{settings.sobol_runs} runs, {settings.starts} Nelder-Mead searches of {settings.local} x "
        f"{settings.local_runs} runs, rechecked by {settings.recheck} fresh runs; "
        f"best Sobol point {max(state['sobol']):.3f}; {path.relative_to(HERE.parent)})"
    )
    return best["value"], note


def protocol_line(task: Task, protocol: RaceProtocol, confirm: int) -> str:
    runs = task.runs(protocol.runs)
    where = (
        "baseline INSIDE the budget (evaluation 1 of K_E for every method)"
        if protocol.baseline_in_budget
        else "baseline OUTSIDE the budget (this project's methods measure it first, K_E + 1 evaluations)"
    )
    if not task.simulated:
        where = where if protocol.baseline_in_budget else "no baseline (this project's strategy without one)"
        return (
            f"protocol: {where}; an evaluation is one noisy draw (sigma {HARTMANN_NOISE}), true value noise-free"
        )
    return (
        f"protocol: {where}; {runs} run{'s' if runs > 1 else ''} per evaluation; "
        f"true value = mean of {confirm} fresh run{'s' if confirm > 1 else ''} at the recommended point"
    )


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


def run_task(task: Task, methods: dict[str, Method], protocol: RaceProtocol, args: argparse.Namespace) -> None:
    bounds = task.bounds()
    best, note = optimum(task, search_settings(args))
    pct = 100.0 / best
    unit = " cm/s" if task.simulated else ""
    outcomes: dict[str, list[Outcome]] = {}
    for label, method in methods.items():
        for seed in range(args.seeds):
            outcome = race(task, method, protocol, args.evaluations, seed, args.confirm)
            outcomes.setdefault(label, []).append(outcome)
            print(
                f"  {task.name} {label:10s} seed {seed}: true value of its pick {outcome.true_value:.3f}{unit}"
                f" ({pct * outcome.true_value:.1f} %), {outcome.wall_s:.1f} s"
                f"{' (saved run)' if outcome.cached else ''}",
                flush=True,
            )

    heading = f"{task.name}: K_E = {args.evaluations}, {args.seeds} seed(s)"
    heading += f"; {protocol_line(task, protocol, args.confirm)}"
    print(f"\n{heading}")
    print(f"% of the optimum = {note}")
    print(f"{'method':12s}{'median':>8s}{'q25':>8s}{'q75':>8s}{'distinct':>10s}{'wall s':>9s}{'opt s/sugg':>12s}")
    for label, runs in outcomes.items():
        median, q25, q75 = median_quartiles([pct * o.true_value for o in runs])
        distinct = statistics.median(o.distinct(bounds) for o in runs)
        wall = statistics.median(o.wall_s for o in runs)
        own = statistics.median(o.optimizer_s / o.suggestions for o in runs)
        print(f"{label:12s}{median:8.1f}{q25:8.1f}{q75:8.1f}{distinct:10.1f}{wall:9.1f}{own:12.2f}")
    for label, runs in outcomes.items():
        for seed, o in enumerate(runs):
            if o.true_value > best:
                print(
                    f"warning: {label} seed {seed} scores {pct * o.true_value:.1f} % of the optimum: the "
                    "optimum's search was not dense enough (or its --confirm runs were lucky)"
                )
    project_methods = [m for m in outcomes if methods[m].project]
    which = "gait.params" if task.simulated else "the box's centre"
    if project_methods and protocol.baseline_in_budget:
        print(
            f"note: every method's first evaluation was the baseline ({which}); "
            f"{', '.join(project_methods)} ran K_E - 1 trials after it."
        )
    elif project_methods and task.simulated:
        print(
            f"note: {', '.join(project_methods)} also evaluated gait.params first (the baseline, outside K_E, "
            "not counted above); its wall time includes it and MLflow tracking."
        )
    elif project_methods:
        print(
            f"note: {', '.join(project_methods)} ran this project's generation strategy through the Ax Client "
            "directly: no baseline (its Sobol node then draws K_S + 1 points, the +1 meant for the baseline)."
        )
    print(
        "opt s/sugg: the optimizer's own seconds per point it chose (peers: wall less the objective's time; "
        "this project's on a simulator task: inside its AxLoop)"
    )
    curves = {
        m: list(pct * np.median([best_so_far(o.values, args.evaluations) for o in runs], axis=0))
        for m, runs in outcomes.items()
    }
    default = not protocol.baseline_in_budget and protocol.runs in (None, task.runs(None))
    where = "in" if protocol.baseline_in_budget else "out"
    suffix = "" if default else f"_{where}-budget_r{task.runs(protocol.runs)}"
    path = OUT_DIR / f"peers_{task.name}{suffix}.png"
    plot(f"{heading}\noptimum: {note.split(' (')[0]}", curves, path)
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
    parser.add_argument(
        "--baseline-in-budget",
        action="store_true",
        help="the baseline is evaluation 1 of K_E for every method (default: this project's, outside K_E)",
    )
    parser.add_argument(
        "--runs-per-evaluation",
        type=int,
        default=None,
        metavar="N",
        help="simulated runs an evaluation averages, every method (default: the config's optimizer.repeats, 3)",
    )
    parser.add_argument("--reference-points", type=int, default=256, help="the optimum search's Sobol points")
    parser.add_argument("--reference-local", type=int, default=50, help="evaluations per local search")
    parser.add_argument("--reference-recheck", type=int, default=20, help="fresh runs per recheck")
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
    first = 1 if args.baseline_in_budget else 0
    if args.evaluations <= INIT_POINTS + first:
        parser.error(f"--evaluations must exceed the {INIT_POINTS} initial points (and the baseline, if inside)")
    if args.runs_per_evaluation is not None and args.runs_per_evaluation < 1:
        parser.error("--runs-per-evaluation must be at least 1")

    quiet()
    protocol = RaceProtocol(args.baseline_in_budget, args.runs_per_evaluation)
    adapters = available(methods, tuple(args.set))
    for name in args.tasks:
        run_task(TASKS[name], adapters, protocol, args)


if __name__ == "__main__":
    main()
