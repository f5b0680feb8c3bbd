"""The Ax side of the loop: a ``Client`` configured from the config, rebuilt from a record on resume."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

from ax.api.client import Client
from ax.api.configs import RangeParameterConfig
from ax.storage.json_store.save import save_experiment
from ax.utils.common.logger import set_ax_logger_levels
from gpytorch.utils.warnings import NumericalWarning
from omegaconf import DictConfig

from allibot.experiment import PointResult
from allibot.optim.record import ABANDONED, COMPLETED, FAILED, RunRecord
from allibot.optim.strategy import build_strategy

OBJECTIVE = "speed_cm_s"
AX_EXPERIMENT_FILE = "ax_experiment.json"


def quiet_ax() -> None:
    """Ax logs every step at INFO; BoTorch and GPyTorch warn on every optimizer restart and
    on the tiny noise of near-identical repeats. Our own progress lines say what matters."""
    set_ax_logger_levels(logging.WARNING)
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
        self.client.set_generation_strategy(
            build_strategy(
                self.opt.strategy,
                self.opt.acquisition,
                int(self.opt.seed_points),
                len(space),
                int(cfg.seed),
                float(self.opt.exploration_ratio),
            )
        )
        self.names = list(space)

    def observation(self, point: PointResult) -> tuple[float, float] | float:
        """Mean speed and its standard error; noise-free with K_D (``optimizer.deterministic``)."""
        mean = point.mean_speed_cm_s
        if self.opt.deterministic:
            return (mean, 0.0)
        return (mean, point.sem_cm_s) if point.sem_cm_s is not None else mean

    def tuned(self, params: dict[str, float]) -> dict[str, float]:
        return {n: float(params[n]) for n in self.names}

    def attach_baseline(self, point: PointResult) -> None:
        index = self.client.attach_baseline(parameters=self.tuned(point.params))
        self._tell(index, point)

    def next_trial(self) -> tuple[int, dict[str, float], str]:
        ((index, params),) = self.client.get_next_trials(max_trials=1).items()
        runs = self.client._experiment.trials[index].generator_runs
        node = runs[0]._generation_node_name if runs else "?"
        return index, {k: float(v) for k, v in params.items()}, node or "?"

    def tell(self, index: int, point: PointResult) -> None:
        self._tell(index, point)

    def _tell(self, index: int, point: PointResult) -> None:
        if point.failed:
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

    def replay(self, record: RunRecord) -> None:
        """Rebuild the experiment from the record: same trials, same order, same indices."""
        baseline = record.data["baseline"]
        index = self.client.attach_baseline(parameters=self.tuned(baseline["params"]))
        self._tell_summary(index, baseline)
        for trial in record.trials:
            index = self.client.attach_trial(parameters=self.tuned(trial["params"]))
            if trial["status"] == COMPLETED:
                self._tell_summary(index, trial)
            elif trial["status"] == FAILED:
                self.client.mark_trial_failed(trial_index=index, failed_reason=trial["reason"] or "failed")
            elif trial["status"] == ABANDONED:
                self.abandon(index, trial["reason"] or "interrupted")
            trial["index"] = index

    def _tell_summary(self, index: int, summary: dict) -> None:
        mean, sem = summary["mean_speed_cm_s"], summary.get("sem_cm_s")
        if mean is None:
            self.client.mark_trial_failed(trial_index=index, failed_reason="no speed")
            return
        value = (mean, 0.0) if self.opt.deterministic else ((mean, sem) if sem is not None else mean)
        self.client.complete_trial(trial_index=index, raw_data={OBJECTIVE: value})

    def save(self, run_dir: Path) -> Path:
        path = run_dir / AX_EXPERIMENT_FILE
        tmp = path.with_name(f".{path.stem}.tmp.json")
        save_experiment(self.client._experiment, str(tmp))
        tmp.replace(path)
        return path
