"""The parts of an optimization, built from its config: the record, the optimizer, the
measuring component, and the subscribers to its events.

Every component is built here and nowhere else, each from its own config section, so that
the procedure (``allibot.optim.run``) reads as the procedure only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from allibot.config.compose import config_yaml
from allibot.config.preflight import load_checked_config
from allibot.config.schema import AllibotConfig
from allibot.core.progress import Progress
from allibot.env.episode import task_from
from allibot.optim.context import context_schedule
from allibot.optim.interrupts import DeferredInterrupts
from allibot.optim.measure import Measurer
from allibot.optim.priors import PriorPoints, absolute_sources, prior_of
from allibot.optim.record import RunRecord
from allibot.optim.settings import acquisition_in_use, parent_run, recorded_optimizer, seed_points_in_use
from allibot.optim.videos import Videos
from allibot.record.results import CONFIG_FILE, ContextResult, Prior
from allibot.tracking.events import Listeners, RunListener
from allibot.tracking.lines import ProgressLines
from allibot.tracking.live import LiveView
from allibot.tracking.live_camera import LiveCamera
from allibot.tracking.messages import Plan
from allibot.tracking.mirror import RecordMirror
from allibot.tracking.mlflow_runs import MlflowRuns
from allibot.tracking.plots import Figures
from allibot.tracking.store import check_server, resolve_uri
from allibot.tracking.trajectories import TrajectoryFiles

if TYPE_CHECKING:  # Ax, torch and MLflow are imported once the first line is out (``assemble``)
    from allibot.env.experiment import Experiment
    from allibot.optim.ax_loop import AxLoop


@dataclass(frozen=True)
class Settings:
    budget: int  # K_E
    repeats: int
    confirm_repeats: int


@dataclass(frozen=True)
class Parts:
    record: RunRecord
    ax: Callable[[], AxLoop]  # builds it: the procedure asks once it needs it, after the baseline
    measurer: Measurer
    listeners: Listeners
    interrupts: DeferredInterrupts
    settings: Settings
    resumed: bool
    videos: Videos  # made after the run's summary line
    live: LiveView | None  # the live page (tracking.live): it lingers after the videos


def assemble(cfg: AllibotConfig, run_dir: Path, progress: Progress, sweep: str | None) -> Parts:
    """With ``resume`` set, the run dir and the config are the saved run's.

    The first line is said as soon as the record's header is made, before Ax, torch and MLflow are
    imported (seconds); Ax is built once the procedure first needs it, after the baseline."""
    resumed = cfg.resume is not None
    if resumed:
        run_dir = Path(cfg.resume).resolve()
        cfg = load_checked_config(run_dir / CONFIG_FILE)
    # The store first: a tracking.uri that cannot be used stops here, before any file is written
    # (a server that does not answer here; a store that cannot be opened below, before any run).
    # A tracking server lost later is said once and caught up with: the record is the truth.
    uri = resolve_uri(cfg.tracking.uri)
    check_server(uri)
    budget = cfg.optimizer.max_evaluations
    task = task_from(cfg.task)
    goal, radius = (float(task.goal_xy[0]), float(task.goal_xy[1])), cfg.task.acceptance_radius_m
    live = LiveView(goal, radius, cfg.tracking, budget, run_dir) if cfg.tracking.live else None
    if cfg.optimizer.prior is not None and not resumed:
        cfg.optimizer.prior = absolute_sources(cfg.optimizer.prior)  # found again on resume, from anywhere
    prior = prior_of(cfg.optimizer, cfg.gait, cfg.tracking.uri)
    record = RunRecord.load(run_dir) if resumed else new_record(cfg, run_dir, prior)
    names = list(cfg.gait.search_space)
    seed_points = seed_points_in_use(cfg.optimizer, prior is not None)
    plan = Plan(budget, seed_points, acquisition_in_use(cfg.optimizer), cfg.optimizer.repeats, run_dir, names)
    mlflow: MlflowRuns | None = None
    lines = ProgressLines(
        progress, plan, lambda: mlflow.runs_page() if mlflow else None, live.url if live is not None else None
    )
    if not resumed:
        lines.announce(record.result)
    ax = ax_when_needed(cfg, prior)
    mlflow = mlflow_runs(cfg, uri, record, run_dir, sweep, progress)
    from allibot.env.experiment import Experiment  # the engines' modules

    experiment = Experiment.of(cfg)
    if live is not None and cfg.tracking.live_camera_fps > 0:
        watch_camera(live, cfg, experiment)
    # In this order: the files before MLflow, whose parent run carries them; the lines last.
    subscribers: list[RunListener] = [
        TrajectoryFiles(run_dir),
        Figures(run_dir, task.goal_xy, task.acceptance_radius_m, names),
        mlflow,
        *([live] if live is not None else []),
        lines,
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
    videos = Videos(cfg, run_dir, progress, mlflow.log_artifacts)
    return Parts(record, ax, measurer, listeners, interrupts, settings, resumed, videos, live)


def watch_camera(live: LiveView, cfg: AllibotConfig, experiment: Experiment) -> None:
    """The live page's camera on ``experiment``'s engine: the robot's camera, or the simulated robot
    rendered on the course; none for a backend with neither."""
    from allibot.render.live_pictures import pictures_of
    from allibot.render.recording import scene_of

    source = pictures_of(experiment.backend, scene_of(cfg, experiment))
    if source is not None:
        live.watch(LiveCamera(source, cfg.tracking.live_camera_fps), cfg.slope)


def mlflow_runs(
    cfg: AllibotConfig, uri: str, record: RunRecord, run_dir: Path, sweep: str | None, progress: Progress
) -> MlflowRuns:
    """The MLflow subscriber on its store, which catches up with the record after an outage."""
    from allibot.tracking.mlflow_tracker import MlflowTracker  # MLflow's imports: after the first line

    tracker = MlflowTracker(
        uri, cfg.tracking.experiment, notify=progress.log, hint=f" (or run: python -m allibot.sync {run_dir})"
    )
    mirror = RecordMirror(tracker, record.result, record.save, parent_run(cfg), cfg.gait.params, run_dir, sweep)
    tracker.guard.catch_up = lambda: str(mirror.sync(live=True))
    return MlflowRuns(mirror, notify=progress.log)


def ax_when_needed(cfg: AllibotConfig, prior: PriorPoints | None) -> Callable[[], AxLoop]:
    """The optimizer, built (Ax and torch imported) when the procedure first asks for it, after the
    baseline: importing Ax on a thread beside the baseline does not pay, the import holding the GIL
    that the episode loop needs between engine steps (docs/design.md, "Start-up")."""

    def build() -> AxLoop:
        from allibot.optim.ax_loop import AxLoop

        return AxLoop.of(cfg, prior)

    return build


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
