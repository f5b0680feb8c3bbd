"""The Ax side of the loop: a ``Client`` configured from the config, rebuilt from a record on resume."""

from __future__ import annotations

import logging
import math
import warnings
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path

from ax.api.client import Client
from ax.api.configs import RangeParameterConfig
from ax.exceptions.core import UnsupportedError
from gpytorch.utils.warnings import NumericalWarning

from allibot.config.schema import AllibotConfig, NoiseModel, OptimizerConfig, Strategy
from allibot.core.logs import adopt_library_loggers
from allibot.optim.ax_private import (
    draw_on_after,
    fitted_model,
    refit_current_node,
    refit_node,
    resume_at_node,
    set_acquisition_options,
)
from allibot.optim.context import CONTEXT_PARAMETER, posterior_mean_maximiser
from allibot.optim.kernel import KernelPriors
from allibot.optim.objectives import (
    COST_METRIC,
    SPEED_METRIC,
    ax_bounds,
    ax_objective,
    cost_sem,
    is_multi_objective,
    predicted,
)
from allibot.optim.pareto import front_of
from allibot.optim.priors import PriorPoints
from allibot.optim.settings import acquisition_in_use, seed_points_in_use
from allibot.optim.strategy import GP_NODE, PER_SECOND, build_strategy, prior_weight
from allibot.record.results import (
    FAILED_SPEED_CM_S,
    ModelBest,
    OptimizationResult,
    ParetoFront,
    PointSummary,
    TrialStatus,
)

AX_EXPERIMENT_FILE = "ax_experiment.json"


def quiet_ax() -> None:
    """Ax logs every step at INFO (to the run's log, see ``allibot.core.logs``); BoTorch and
    GPyTorch warn on every optimizer restart and on the tiny noise of near-identical
    repeats. Our own progress lines say what matters."""
    adopt_library_loggers()
    # With few points Ax's cross-validation calls most fits unreliable and its best-point
    # search then falls back on the raw data: expected, and ``best_model`` records the result.
    for name in ("ax.adapter.cross_validation", "ax.service.utils.best_point"):
        logging.getLogger(name).setLevel(logging.ERROR)
    for name in ("botorch", "gpytorch", "linear_operator"):
        logging.getLogger(name).setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"botorch\..*")
    warnings.filterwarnings("ignore", category=NumericalWarning)
    # Two objectives without optimizer.min_speed_cm_s / max_cost_of_transport: Ax infers the front's
    # thresholds, as documented, and says so on every fit; its MOO utilities copy a tensor it warns about.
    warnings.filterwarnings("ignore", message="Encountered a `MultiObjective` without objective thresholds")
    warnings.filterwarnings("ignore", category=UserWarning, module=r"ax\.generators\.torch\.botorch_moo_utils")
    # The multi-task GP's task kernel indexes with a sparse tensor, and torch warns once per
    # process that it does not check it (optimizer.transfer=mtgp).
    warnings.filterwarnings("ignore", message="Sparse invariant checks are implicitly disabled")
    # A point without a cost of transport is told with its speed alone, as documented (``tell``):
    # Ax's client warns of the missing metric on every such point, and again on every resume's replay.
    logging.getLogger("ax.api.client").addFilter(not_a_partial_data_notice)


def not_a_partial_data_notice(record: logging.LogRecord) -> bool:
    """False for Ax's "marked COMPLETED but missing optimization config metrics" (see ``quiet_ax``)."""
    return "missing optimization config metrics" not in record.getMessage()


class AxLoop:
    """The optimizer: an Ax ``Client`` over the gait's search space, told every measured point.

    **Arguments** (``AxLoop.of(cfg, prior)`` takes them from the config): ``opt`` the
    ``optimizer`` section (strategy, K_S ``seed_points``, K_A ``acquisition``, K_D
    ``deterministic``, ``noise``, ``incumbent``, ``exploration_ratio``, ``objectives``,
    ``context``); ``search_space`` tuned name -> [low, high] (``gait.search_space``, the
    gait's units); ``seed`` (``seed``); ``baseline_slope_deg`` (``slope``, deg); ``name``
    the Ax experiment's; ``prior`` the earlier runs' points (``optimizer.prior``): the GP's
    mean is then their landscape, and ``optimizer.prior_seed_points`` Sobol points replace
    ``seed_points``.

    **Promise**: ``next_trial`` gives a trial's index, tuned parameters and generating node;
    ``tell`` gives Ax a point's mean speed (cm/s), and its cost of transport with two
    objectives; ``replay`` rebuilds the same experiment from a record on resume (same
    trials, order and indices); ``best_model``, ``pareto_front`` and ``recommend`` are
    the model's recommendations; ``save`` writes Ax's snapshot beside the record. It never
    decides when the run ends: the procedure counts the budget (``Optimization``).

    With ``optimizer.context=slope`` the experiment has one more range parameter, ``slope_deg`` over
    ``optimizer.context_range``, which every trial fixes (``next_trial``) and the record keeps
    (``allibot.optim.context``); the tuned names stay the gait's.

    **Override points**: the ``optimizer.*`` keys; a new acquisition or strategy is a node of
    ``allibot.optim.strategy``.
    """

    def __init__(
        self,
        opt: OptimizerConfig,
        search_space: Mapping[str, Sequence[float]],
        seed: int,
        baseline_slope_deg: float,
        name: str,
        prior: PriorPoints | None = None,
    ) -> None:
        """``search_space``: tuned name -> [low, high]; ``baseline_slope_deg``: where the baseline runs
        (with a context too); ``name``: the Ax experiment's."""
        quiet_ax()
        self.opt = opt
        space = {key: (low, high) for key, (low, high) in search_space.items()}
        self.space = space
        self.seed = seed
        self.contextual = opt.context is not None
        self.baseline_slope_deg = baseline_slope_deg
        context = (
            [RangeParameterConfig(name=CONTEXT_PARAMETER, parameter_type="float", bounds=tuple(opt.context_range))]
            if self.contextual
            else []
        )
        self.client = Client(random_seed=seed)
        self.client.configure_experiment(
            parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=b) for n, b in space.items()]
            + context,
            name=name,
        )
        self.multi_objective = is_multi_objective(opt)
        # What chooses the GP's points (the start line and the parent run's tag say it too).
        self.acquisition = acquisition_in_use(opt)
        self.client.configure_optimization(objective=ax_objective(opt), outcome_constraints=ax_bounds(opt) or None)
        self.seed_points = seed_points_in_use(opt, prior is not None)  # K_S
        self.strategy = build_strategy(
            opt.strategy,
            self.acquisition,
            self.seed_points,
            len(space) + len(context),  # the kernel's length-scale prior scales with every input
            seed,
            opt.exploration_ratio,
            opt.incumbent,
            KernelPriors.of(opt),
            prior=prior,
            bounds=list(space.values()),
            transfer=opt.transfer,
        )
        self.client.set_generation_strategy(self.strategy)
        self.names = list(space)
        self.prior = prior
        self.costs: list[list[float]] = []  # [*tuned params, seconds] of each measured point, for EI per second
        self.sems: dict[str, list[float]] = {}  # metric -> the standard errors told so far (noise=measured)

    @classmethod
    def of(cls, cfg: AllibotConfig, prior: PriorPoints | None = None) -> AxLoop:
        """The loop a run's config describes: its optimizer settings over its gait's search space."""
        name = f"allibot-{cfg.gait.name}-{cfg.terrain.name}"
        return cls(cfg.optimizer, cfg.gait.search_space, cfg.seed, cfg.slope, name, prior)

    def observation(
        self, mean: float, sem: float | None, metric: str = SPEED_METRIC
    ) -> tuple[float, float] | float:
        """What Ax is told of a point: its mean speed, with the standard error for
        ``optimizer.noise=measured``, noise-free with K_D (``optimizer.deterministic``), or
        alone (``fitted``, MATLAB's way: the GP fits one noise level to all points)."""
        if self.opt.deterministic:
            return (mean, 0.0)
        if self.opt.noise == NoiseModel.measured:
            # A point without a standard error of its own (a failed GP point, a single run) is told
            # the largest one measured so far: the GP's fixed-noise likelihood needs one per point.
            measured = self.sems.setdefault(metric, [])
            if sem is not None:
                measured.append(sem)
                return (mean, sem)
            if measured:
                return (mean, max(measured))
        return mean

    def tuned(self, params: dict[str, float]) -> dict[str, float]:
        return {n: float(params[n]) for n in self.names}

    def _ax_parameters(self, params: dict[str, float], slope_deg: float | None) -> dict[str, float]:
        """A point as Ax knows it: the tuned names, and the slope with a context."""
        tuned = self.tuned(params)
        return {**tuned, CONTEXT_PARAMETER: float(slope_deg)} if self.contextual else tuned

    def attach_baseline(self, point: PointSummary) -> None:
        slope = self.baseline_slope_deg
        self.tell(
            self.client.attach_baseline(parameters=self._ax_parameters(point.params, slope)), point, "", slope
        )

    def next_trial(self, slope_deg: float | None = None) -> tuple[int, dict[str, float], str]:
        """The next trial's index, tuned parameters, and the node that generated it (Sobol, GP ...).
        With a context, ``slope_deg`` is fixed: Ax chooses the gait for that slope."""
        if self.opt.acquisition == PER_SECOND and self.opt.strategy == Strategy.bo:
            set_acquisition_options(self.strategy, GP_NODE, costs=list(self.costs))
        fixed = {CONTEXT_PARAMETER: float(slope_deg)} if self.contextual else None
        ((index, params),) = self.client.get_next_trials(max_trials=1, fixed_parameters=fixed).items()
        return index, self.tuned(params), self.strategy.current_node_name

    def prior_weight(self) -> float | None:
        """The weight the GP last gave the prior: the fitted w of its landscape
        (``optimizer.transfer=prior_mean``) or the fitted correlation between the prior's task
        and the robot's (``mtgp``); 0 when the cold GP was chosen over the prior's
        (``strategy.gp_node``); None without a prior or before the first GP trial."""
        model = fitted_model(self.strategy, GP_NODE) if self.prior is not None else None
        return None if model is None else prior_weight(model)

    def tell(self, index: int, point: PointSummary, generator: str = "", slope_deg: float | None = None) -> None:
        """A measured point, or a failed one: a failed seed point is replaced (Ax ``FAILED``, so
        the GP starts from K_S points with data, as MATLAB's does); a failed GP point is an
        outcome the GP learns from, as bayesopt models its errors: no progress, 0 cm/s.
        With two objectives, a point without a cost of transport (it moved less than 1 cm, or
        failed) tells Ax its speed alone: no number stands for "transported nothing", and its
        speed already places it off the front (docs/optimizer.md, "Multi-objective").
        The point's cost (its wall time) is kept for EI per second, failed or not (with a context, at
        its ``slope_deg``: the timing GP has the GP's inputs)."""
        if point.seconds is not None:
            where = list(self._ax_parameters(point.params, slope_deg).values())
            self.costs.append(where + [float(point.seconds)])
        if point.mean_speed_cm_s is not None:
            value = self.observation(point.mean_speed_cm_s, point.sem_cm_s)
        elif generator == GP_NODE:
            value = self.observation(FAILED_SPEED_CM_S, None)
        else:
            self.client.mark_trial_failed(trial_index=index, failed_reason=point.reason or "no speed")
            return
        raw_data = {SPEED_METRIC: value}
        if self.multi_objective and point.mean_speed_cm_s is not None and point.mean_cost_of_transport is not None:
            raw_data[COST_METRIC] = self.observation(point.mean_cost_of_transport, cost_sem(point), COST_METRIC)
        self.client.complete_trial(trial_index=index, raw_data=raw_data)

    def abandon(self, index: int, reason: str) -> None:
        """An interrupted trial was never measured: its point is dropped, neither data nor pending.

        Ax treats an ``ABANDONED`` trial's point as pending for ever, and the analytic
        acquisitions (log-EI behind ``ei_plus`` and ``ei``, UCB, PI) accept no pending
        points, so resuming after an interrupted GP trial crashed. ``FAILED`` is what
        Ax has for "ran, gave no data, may be suggested again" (docs/optimizer.md,
        "Interrupted trials"). The record keeps the trial as ``abandoned``.
        """
        self.client.mark_trial_failed(trial_index=index, failed_reason=f"abandoned: {reason}")

    def replay(self, record: OptimizationResult) -> None:
        """Rebuild the experiment from the record: same trials, same order, same indices."""
        self.attach_baseline(record.baseline.measurement)
        for trial in record.trials:
            point = trial.measurement
            index = self.client.attach_trial(parameters=self._ax_parameters(point.params, trial.slope_deg))
            if trial.status == TrialStatus.ABANDONED:
                self.abandon(index, point.reason or "interrupted")
            else:
                self.tell(index, point, trial.generator, trial.slope_deg)
            trial.index = index
        # Each trial not interrupted took one point of its generator's sequence; an interrupted
        # one's point is drawn again, once.
        measured = Counter(t.generator for t in record.trials if t.status != TrialStatus.ABANDONED)
        draw_on_after(self.strategy, measured, len(self.space))
        if record.trials and record.trials[-1].generator in self.strategy.nodes_by_name:
            resume_at_node(self.strategy, record.trials[-1].generator)  # where the interrupted run was

    def best_model(self) -> ModelBest | None:
        """The sampled point the GP predicts best, with its prediction; None without a model
        (the comparison strategies, or a single trial: its model cannot be cross-validated)."""
        if (
            self.opt.strategy != Strategy.bo or self.multi_objective or self.contextual
        ):  # the front, or one per slope
            return None
        refit_current_node(self.strategy)  # the model that predicts has seen every trial, the last one too
        try:
            params, prediction, index, _ = self.client.get_best_parameterization(use_model_predictions=True)
        except UnsupportedError:  # a GP trial but fewer than two trials to cross-validate its model on
            return None
        return ModelBest(int(index), self.tuned(params), *predicted(prediction, SPEED_METRIC))

    def recommend(
        self, slopes: list[float], record: OptimizationResult
    ) -> list[tuple[dict[str, float], float | None, float | None]]:
        """With a context, per slope: the tuned parameters the GP, refitted on every trial, predicts
        fastest there (the posterior mean's maximiser, the slope fixed), with the predicted mean and
        standard error. Every measured gait (baseline and trials, at any slope) is a candidate too."""
        from ax.core.observation import ObservationFeatures

        adapter = refit_node(self.strategy, GP_NODE)  # once: it has seen every trial, the last one too

        def predict(points: list[dict[str, float]]) -> list[tuple[float | None, float | None]]:
            means, covariances = adapter.predict(
                observation_features=[ObservationFeatures(parameters=p) for p in points]
            )
            speed, variance = means[SPEED_METRIC], covariances[SPEED_METRIC][SPEED_METRIC]
            return [
                predicted({SPEED_METRIC: (m, math.sqrt(v) if v >= 0 else math.nan)}, SPEED_METRIC)
                for m, v in zip(speed, variance, strict=True)
            ]

        measured = ([record.baseline] if record.baseline else []) + list(record.completed_trials())
        sampled = [p.measurement.params for p in measured]
        return [posterior_mean_maximiser(predict, self.space, s, sampled, self.seed) for s in slopes]

    def pareto_front(self, record: OptimizationResult) -> ParetoFront:
        """The sampled points on the front of speed and cost of transport, as the model predicts them."""
        refit_current_node(self.strategy)  # the model that predicts has seen every trial (Ax 1.3 does too)
        front = self.client.get_pareto_frontier(use_model_predictions=True)
        return front_of(front, record, self.tuned, self.opt.min_speed_cm_s, self.opt.max_cost_of_transport)

    def save(self, run_dir: Path) -> Path:
        """The Ax client's snapshot (experiment and generation strategy), loadable with
        ``Client.load_from_json_file``."""
        path = run_dir / AX_EXPERIMENT_FILE
        tmp = path.with_name(f".{path.stem}.tmp.json")
        self.client.save_to_json_file(str(tmp))
        tmp.replace(path)
        return path
