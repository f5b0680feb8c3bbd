"""The parts of an optimization, built from its config: the record, the optimizer, the
measuring component, and the subscribers to its events.

Every component is built here and nowhere else, each from its own config section, so that
the procedure (``allibot.optim.run``) reads as the procedure only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from allibot.config.compose import config_yaml
from allibot.config.preflight import load_checked_config
from allibot.config.schema import AllibotConfig
from allibot.core.progress import Progress
from allibot.env.episode import task_from
from allibot.env.experiment import Experiment
from allibot.optim.ax_loop import AxLoop
from allibot.optim.context import context_schedule
from allibot.optim.interrupts import DeferredInterrupts
from allibot.optim.measure import Measurer
from allibot.optim.priors import PriorPoints, absolute_sources, prior_of
from allibot.optim.record import RunRecord
from allibot.optim.settings import parent_run, recorded_optimizer
from allibot.record.results import CONFIG_FILE, ContextResult, Prior
from allibot.tracking.events import Listeners, RunListener
from allibot.tracking.lines import ProgressLines
from allibot.tracking.live import LiveView
from allibot.tracking.messages import Plan
from allibot.tracking.mirror import RecordMirror
from allibot.tracking.mlflow_runs import MlflowRuns
from allibot.tracking.mlflow_tracker import MlflowTracker
from allibot.tracking.plots import Figures
from allibot.tracking.store import resolve_uri
from allibot.tracking.trajectories import TrajectoryFiles


@dataclass(frozen=True)
class Settings:
    budget: int  # K_E
    repeats: int
    confirm_repeats: int


@dataclass(frozen=True)
class Parts:
    record: RunRecord
    ax: AxLoop
    measurer: Measurer
    listeners: Listeners
    interrupts: DeferredInterrupts
    settings: Settings
    resumed: bool


def assemble(cfg: AllibotConfig, run_dir: Path, progress: Progress, sweep: str | None) -> Parts:
    """With ``resume`` set, the run dir and the config are the saved run's."""
    resumed = cfg.resume is not None
    if resumed:
        run_dir = Path(cfg.resume).resolve()
        cfg = load_checked_config(run_dir / CONFIG_FILE)
    # The store first: a tracking.uri that cannot be used stops here, before any file is written.
    # A tracking server lost later is said once and caught up with: the record is the truth.
    tracker = MlflowTracker(
        resolve_uri(cfg.tracking.uri),
        cfg.tracking.experiment,
        notify=progress.log,
        hint=f" (or run: python -m allibot.sync {run_dir})",
    )
    budget = cfg.optimizer.max_evaluations
    task = task_from(cfg.task)
    goal, radius = (float(task.goal_xy[0]), float(task.goal_xy[1])), cfg.task.acceptance_radius_m
    live = LiveView(goal, radius, cfg.tracking.live_port, budget) if cfg.tracking.live else None
    if cfg.optimizer.prior is not None and not resumed:
        cfg.optimizer.prior = absolute_sources(cfg.optimizer.prior)  # found again on resume, from anywhere
    prior = prior_of(cfg.optimizer, cfg.gait, cfg.tracking.uri)
    record = RunRecord.load(run_dir) if resumed else new_record(cfg, run_dir, prior)
    experiment = Experiment.of(cfg)
    ax = AxLoop.of(cfg, prior)
    mirror = RecordMirror(tracker, record.result, record.save, parent_run(cfg), cfg.gait.params, run_dir, sweep)
    tracker.guard.catch_up = lambda: str(mirror.sync(live=True))
    mlflow = MlflowRuns(mirror, notify=progress.log)
    names = list(cfg.gait.search_space)
    plan = Plan(budget, ax.seed_points, ax.acquisition, cfg.optimizer.repeats, run_dir, names)
    # In this order: the files before MLflow, whose parent run carries them; the lines last.
    subscribers: list[RunListener] = [
        TrajectoryFiles(run_dir),
        Figures(run_dir, task.goal_xy, task.acceptance_radius_m, names),
        mlflow,
        *([live] if live is not None else []),
        ProgressLines(progress, plan, mlflow.runs_page, live.url if live is not None else None),
    ]
    listeners = Listeners(subscribers)
    interrupts = DeferredInterrupts()
    settings = Settings(budget, cfg.optimizer.repeats, cfg.optimizer.confirm_repeats)
    measurer = Measurer(
        cfg.slope,
        experiment,
        lambda slope: Experiment.of(dataclasses.replace(cfg, slope=slope)),
        interrupts,
        listeners,
    )
    return Parts(record, ax, measurer, listeners, interrupts, settings, resumed)


def new_record(cfg: AllibotConfig, run_dir: Path, prior: PriorPoints | None) -> RunRecord:
    """The run dir with its config, and the record's header (written by the first save)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / CONFIG_FILE).write_text(config_yaml(cfg))
    record = RunRecord.start(
        run_dir,
        cfg.header(),
        optimizer=recorded_optimizer(cfg.optimizer),
        search_space=cfg.gait.search_space,
    )
    if prior is not None:
        record.result.prior = Prior(list(prior.sources), len(prior.y))
    if cfg.optimizer.context is not None:
        record.result.context = ContextResult(
            cfg.optimizer.context.value,
            [float(v) for v in cfg.optimizer.context_range],
            context_schedule(cfg.optimizer),
        )
    return record
