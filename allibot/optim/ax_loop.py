"""The Ax side of the loop: a ``Client`` configured from the config, rebuilt from a record on resume."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

from ax.api.client import Client
from ax.api.configs import RangeParameterConfig
from gpytorch.utils.warnings import NumericalWarning
from omegaconf import DictConfig

from allibot.logs import adopt_library_loggers
from allibot.optim.strategy import build_strategy
from allibot.results import OptimizationResult, PointSummary, TrialStatus

OBJECTIVE = "speed_cm_s"
AX_EXPERIMENT_FILE = "ax_experiment.json"


def quiet_ax() -> None:
    """Ax logs every step at INFO (to the run's log, see ``allibot.logs``); BoTorch and
    GPyTorch warn on every optimizer restart and on the tiny noise of near-identical
    repeats. Our own progress lines say what matters."""
    adopt_library_loggers()
    for name in ("botorch", "gpytorch", "linear_operator"):
        logging.getLogger(name).setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"botorch\..*")
    warnings.filterwarnings("ignore", category=NumericalWarning)


class AxLoop:
    def __init__(self, cfg: DictConfig) -> None:
        quiet_ax()
        self.opt = cfg.optimizer
        space = {name: (float(lo), float(hi)) for name, (lo, hi) in cfg.gait.search_space.items()}
        self.client = Client(random_seed=int(cfg.seed))
        self.client.configure_experiment(
            parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=b) for n, b in space.items()],
            name=f"allibot-{cfg.gait.name}-{cfg.terrain.name}",
        )
        self.client.configure_optimization(objective=OBJECTIVE)
        self.strategy = build_strategy(
            self.opt.strategy,
            self.opt.acquisition,
            int(self.opt.seed_points),
            len(space),
            int(cfg.seed),
            float(self.opt.exploration_ratio),
        )
        self.client.set_generation_strategy(self.strategy)
        self.names = list(space)

    def observation(self, point: PointSummary) -> tuple[float, float] | float:
        """Mean speed and its standard error; noise-free with K_D (``optimizer.deterministic``)."""
        mean = point.mean_speed_cm_s
        if self.opt.deterministic:
            return (mean, 0.0)
        return (mean, point.sem_cm_s) if point.sem_cm_s is not None else mean

    def tuned(self, params: dict[str, float]) -> dict[str, float]:
        return {n: float(params[n]) for n in self.names}

    def attach_baseline(self, point: PointSummary) -> None:
        self.tell(self.client.attach_baseline(parameters=self.tuned(point.params)), point)

    def next_trial(self) -> tuple[int, dict[str, float], str]:
        """The next trial's index, tuned parameters, and the node that generated it (Sobol, GP ...)."""
        ((index, params),) = self.client.get_next_trials(max_trials=1).items()
        return index, {k: float(v) for k, v in params.items()}, self.strategy.current_node_name

    def tell(self, index: int, point: PointSummary) -> None:
        if point.mean_speed_cm_s is None:
            self.client.mark_trial_failed(trial_index=index, failed_reason=point.reason or "no speed")
        else:
            self.client.complete_trial(trial_index=index, raw_data={OBJECTIVE: self.observation(point)})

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
        self.attach_baseline(record.baseline)
        for trial in record.trials:
            index = self.client.attach_trial(parameters=self.tuned(trial.params))
            if trial.status == TrialStatus.ABANDONED:
                self.abandon(index, trial.reason or "interrupted")
            else:
                self.tell(index, trial)
            trial.index = index

    def save(self, run_dir: Path) -> Path:
        """The Ax client's snapshot (experiment and generation strategy), loadable with
        ``Client.load_from_json_file``."""
        path = run_dir / AX_EXPERIMENT_FILE
        tmp = path.with_name(f".{path.stem}.tmp.json")
        self.client.save_to_json_file(str(tmp))
        tmp.replace(path)
        return path
