"""``mode=optimize``: the thesis's procedure (chapter 6), recorded trial by trial.

Baseline first (the hand-tuned ``gait.params``, same repeats, attached to the experiment
so it informs the surrogate, outside K_E), then K_E evaluations: K_S Sobol seed points
and the GP with K_A. After every trial ``result.json`` and the Ax experiment are written
atomically and the trial's MLflow child run is closed. ``resume=<run dir>`` continues
from the record; Ctrl-C abandons the running trial, saves, and says how to resume; an
unexpected error does the same in one line, with the traceback in the run's log.

With ``optimizer.context=slope`` one optimization spans slopes: each trial runs at the
schedule's next slope (``allibot.optim.context``) on engines built for it, and the end
recommends and confirms a gait per slope instead of one best (docs/optimizer.md, "Context").
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from allibot.config.compose import load_saved_config
from allibot.config.schema import context_schedule, recorded_optimizer
from allibot.config.validate import validate
from allibot.core.errors import EXIT_FAILED, EXIT_INTERRUPTED, append_traceback, describe
from allibot.core.interfaces import Observation
from allibot.core.progress import Progress, format_params, format_speed
from allibot.env.episode import EpisodeResult, task_from
from allibot.env.experiment import Experiment, PointResult
from allibot.optim.ax_loop import AxLoop
from allibot.optim.context import recommended_slopes, slope_for
from allibot.optim.interrupts import DeferredInterrupts
from allibot.optim.pareto import describe_front
from allibot.optim.priors import absolute_sources, describe_prior, prior_of
from allibot.optim.record import RunRecord
from allibot.record.results import (
    CONFIG_FILE,
    GP_GENERATOR,
    LOG_FILE,
    Best,
    Confirmation,
    ContextRecommendation,
    ContextResult,
    Header,
    OptimizationResult,
    PointSummary,
    Prior,
    RunStatus,
    Trial,
    TrialStatus,
)
from allibot.tracking.live import LivePage, LiveState
from allibot.tracking.mirror import RecordMirror
from allibot.tracking.mlflow_tracker import MlflowTracker
from allibot.tracking.plots import convergence_plot, pareto_plot, trajectory_plot
from allibot.tracking.store import resolve_uri

TRAJECTORY_DIR = "trajectories"
CONFIRMATION_POINT = 10_000  # the confirmation runs' seeds differ from every trial's


def reached(point: PointSummary | Best) -> str:
    """``2/3``: runs of the point that reached the goal."""
    return f"{point.reached}/{point.runs}"


class Optimization:
    def __init__(self, cfg: DictConfig, run_dir: Path, progress: Progress, sweep: str | None) -> None:
        self.resumed = cfg.resume is not None
        if self.resumed:
            run_dir = Path(cfg.resume).resolve()
            cfg = load_saved_config(run_dir / CONFIG_FILE)
            validate(cfg)
        # The store first: a tracking.uri that cannot be used stops here, before any file is written.
        # A tracking server lost later is said once and caught up with: the record is the truth.
        self.tracker = MlflowTracker(
            resolve_uri(cfg.tracking.uri),
            cfg.tracking.experiment,
            notify=progress.log,
            hint=f" (or run: python -m allibot.sync {run_dir})",
        )
        goal, radius = task_from(cfg.task).goal_xy, float(cfg.task.acceptance_radius_m)
        self.live = LiveState((float(goal[0]), float(goal[1])), radius)  # what the live page shows
        self.live_page = LivePage(self.live, int(cfg.tracking.live_port)) if cfg.tracking.live else None
        if cfg.optimizer.prior is not None and not self.resumed:
            cfg.optimizer.prior = absolute_sources(cfg.optimizer.prior)  # found again on resume, from anywhere
        self.prior = prior_of(cfg)
        if self.resumed:
            self.record = RunRecord.load(run_dir)
        else:
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / CONFIG_FILE).write_text(OmegaConf.to_yaml(cfg, resolve=True))
            self.record = RunRecord.start(
                run_dir,
                Header.from_config(cfg),
                optimizer=recorded_optimizer(cfg.optimizer),
                search_space=OmegaConf.to_container(cfg.gait.search_space, resolve=True),
            )
            if self.prior is not None:
                self.result.prior = Prior(list(self.prior.sources), len(self.prior.y))
            if cfg.optimizer.context is not None:
                self.result.context = ContextResult(
                    str(cfg.optimizer.context),
                    [float(v) for v in cfg.optimizer.context_range],
                    context_schedule(cfg.optimizer),
                )
        self.cfg, self.run_dir, self.progress, self.sweep = cfg, run_dir, progress, sweep
        self.budget = int(cfg.optimizer.max_evaluations)
        self.repeats = int(cfg.optimizer.repeats)
        self.experiment = Experiment(cfg)
        # optimizer.context=slope: an engine per slope, built when a trial first runs there; the
        # baseline's slope (cfg.slope) is the one above.
        self._experiments: dict[float, Experiment] = {float(cfg.slope): self.experiment}
        self.ax = AxLoop(cfg, self.prior)
        self._current: tuple[Trial | None, str | None] | None = None  # the point being measured
        self._doing = "starting"  # what the loop is doing, for the one-line error
        self.interrupts = DeferredInterrupts()
        self.mirror = RecordMirror(self.tracker, self.result, self.record.save, cfg, run_dir, sweep)
        self.tracker.guard.catch_up = lambda: str(self.mirror.sync(live=True))

    @property
    def result(self) -> OptimizationResult:
        return self.record.result

    # ----------------------------------------------------------------------------------
    def run(self) -> OptimizationResult:
        with self.interrupts:
            try:
                self._start_or_resume()
                while self.record.used_budget() < self.budget:
                    self.interrupts.checkpoint()
                    self._trial()
                self.interrupts.checkpoint()
                self._recommend_and_confirm()
                self.result.status = RunStatus.COMPLETED
                self._doing = "writing the summary"
                self._finish()
                return self.result
            except KeyboardInterrupt:
                self._stop(RunStatus.INTERRUPTED, "interrupted (Ctrl-C)", parent_status="KILLED")
                self.progress.log(
                    f"interrupted: {self.record.used_budget()}/{self.budget} evaluations kept; "
                    f"resume with: python -m allibot resume={self.run_dir}"
                )
                raise SystemExit(EXIT_INTERRUPTED) from None
            except Exception as exc:  # anything unexpected: keep the record, say so in one line
                self._failed(exc)
                raise SystemExit(EXIT_FAILED) from None
            finally:
                for experiment in self._experiments.values():
                    experiment.close()
                if self.live_page is not None:
                    self.live_page.close()

    def _start_or_resume(self) -> None:
        cfg = self.cfg
        if self.resumed:
            self._doing = "resuming"
            self._reconcile_tracking()
            self.result.status = RunStatus.RUNNING
            if self.result.baseline is not None:
                self.ax.replay(self.result)
            self.record.save()
            self.progress.log(
                f"resumed {self.run_dir}: {self.record.used_budget()}/{self.budget} evaluations done"
            )
        else:
            self.result.mlflow_run_id = self.mirror.start_parent(**self._prior_tags())
            self.record.save()
            context = self.result.context
            where = (
                f"slopes {', '.join(f'{s:+g}' for s in context.schedule)} in turn "
                f"(one GP over gait and slope, baseline at {cfg.slope:+g} deg)"
                if context is not None
                else f"{cfg.slope:+g} deg"
            )
            self.progress.log(
                f"optimize {cfg.gait.name} on {cfg.terrain.name} {where} "
                f"({cfg.backend.name}): K_E={self.budget}, K_S={self.ax.seed_points}, "
                f"{self.ax.acquisition}, {self.repeats} repeat(s); run dir {self.run_dir}"
            )
        if self.prior is not None:
            self.progress.log(f"prior: {describe_prior(self.result.prior)}")
        if self.live_page is not None:
            self.progress.log(f"live page: {self.live_page.url} (on this machine only)")
        if self.result.baseline is None:
            self._baseline()

    def _prior_tags(self) -> dict[str, str]:
        """The parent run links its prior's runs: their MLflow run ids (or run dirs, untracked)."""
        if self.result.prior is None:
            return {}
        sources = self.result.prior.sources
        return {"prior_runs": ",".join(s.mlflow_run_id or s.run_dir for s in sources)[:5000]}

    def _note_prior_weight(self, index: int, n: int) -> str:
        """Record the weight the GP gave the prior when it chose trial ``index``; a note for the progress line."""
        prior, weight = self.result.prior, self.ax.prior_weight()
        if prior is None or weight is None:
            return ""
        prior.weight, prior.weights[str(index)] = weight, weight
        self.tracker.log_metric("prior_weight", weight, n)
        return f"; prior weight {weight:.2f}"

    def _reconcile_tracking(self) -> None:
        """Make MLflow agree with the record before going on (the record is the truth)."""
        abandoned = self.record.abandon_interrupted("interrupted; replaced after resume")
        if self.tracker.run_status(self.result.mlflow_run_id) is None:
            # The record came from another store (copied run dir, new server): mirror it whole.
            previous = self.result.mlflow_run_id
            self.mirror.sync()
            self.progress.log(
                f"MLflow run {previous} is not in {self.tracker.uri}: "
                f"tracking the record as run {self.result.mlflow_run_id}"
            )
            return
        for trial in abandoned:
            if trial.mlflow_run_id:
                self.tracker.kill_child(trial.mlflow_run_id, trial.reason)
        # A kill between saving the record and closing the MLflow run leaves that run open.
        for point in self.record.finished_points():
            if point.mlflow_run_id and self.tracker.run_status(point.mlflow_run_id) == "RUNNING":
                self.tracker.finish_child(point.mlflow_run_id, point, point.status)
        pending = self.result.baseline_mlflow_run_id
        if self.result.baseline is None and pending:
            self.tracker.kill_child(pending, "interrupted; baseline run again after resume")
        confirmation = self.result.confirmation
        if confirmation is not None and confirmation.status == TrialStatus.RUNNING:
            if confirmation.mlflow_run_id:
                self.tracker.kill_child(confirmation.mlflow_run_id, "interrupted; confirmed again after resume")
            self.result.confirmation = None
        for recommendation in self.result.context.recommendations if self.result.context else []:
            confirmation = recommendation.confirmation
            if confirmation is not None and confirmation.status == TrialStatus.RUNNING:
                if confirmation.mlflow_run_id:
                    self.tracker.kill_child(
                        confirmation.mlflow_run_id, "interrupted; confirmed again after resume"
                    )
                recommendation.confirmation = None
        self.tracker.reopen_parent(self.result.mlflow_run_id)

    def _baseline(self) -> None:
        self._doing = "the baseline"
        params = self.experiment.baseline_params
        run_id = self.tracker.start_child("baseline", params, {"trial": "baseline"})
        self.result.baseline_mlflow_run_id = run_id
        self.record.save()
        self._current = (None, run_id)
        point = self._measure("baseline", params, params, self.repeats, point=0)
        summary = point.summary()
        self.ax.attach_baseline(summary)
        baseline = self.record.set_baseline(summary, run_id)
        self.tracker.finish_child(run_id, baseline, baseline.status)
        self._save_trajectories("baseline", point)
        self._current = None
        self.progress.log(f"baseline {format_params(params)}: {format_speed(baseline.speed_cm_s)}")

    def _trial(self) -> None:
        n = self.record.used_budget() + 1
        context = self.result.context
        slope = slope_for(context.schedule, n) if context is not None else None
        self._doing = f"choosing trial {n}"
        index, tuned, node = self.ax.next_trial(slope)
        prior_note = self._note_prior_weight(index, n) if node == GP_GENERATOR else ""
        params = self.experiment.params_with(tuned)
        run_id = self.tracker.start_child(
            f"trial-{n:03d}", with_slope(params, slope), trial_tags(index, node, slope)
        )
        trial = self.record.begin_trial(index, tuned, node, run_id, slope)
        self._current = (trial, run_id)
        at = "" if slope is None else f" at {slope:+g} deg"
        self._doing = f"trial {n} [{node}]{at}"
        self.progress.update(f"trial {n}/{self.budget} [{node}]{at} {format_params(tuned)} ...")
        point = self._measure(
            f"trial {n}/{self.budget} [{node}]{at}",
            tuned,
            params,
            self.repeats,
            point=index,
            on_episode=lambda k, e: self.progress.update(
                f"trial {n}/{self.budget} [{node}] run {k + 1}/{self.repeats}: {format_speed(e.speed_cm_s)}"
            ),
            slope_deg=slope,
        )
        summary = point.summary()
        self.ax.tell(index, summary, node, slope)
        self.record.finish_trial(trial, summary)
        self.tracker.finish_child(run_id, trial, trial.status)
        self._save_trajectories(f"trial-{index:03d}", point)
        self._current = None
        best = self.result.best
        self.tracker.log_progress(n, best.speed_cm_s if best else None)
        self.progress.log(
            f"trial {n}/{self.budget} [{node}]{at} {format_params(tuned)}: {format_speed(summary.mean_speed_cm_s)}"
            + (f" ({trial.status}: {summary.reason})" if trial.status == TrialStatus.FAILED else "")
            + f"; best{'' if context is None else f' at {self.cfg.slope:+g} deg'} "
            + format_speed(best.speed_cm_s if best else None)
            + prior_note
        )

    def _recommend_and_confirm(self) -> None:
        """The model's best point (two objectives: the front, and its fastest point), then
        ``optimizer.confirm_repeats`` fresh runs at it.

        The highest of many noisy means is biased upward (the winner's curse): the
        confirmed speed is the honest figure for the recommended gait (docs/optimizer.md)."""
        self._doing = "recommending a point"
        result = self.result
        if result.context is not None:
            self._recommend_and_confirm_per_slope(result.context)
            return
        if self.ax.multi_objective:
            if result.pareto_front is None:
                self._doing = "finding the Pareto front"
                result.pareto_front = self.ax.pareto_front(result)
                self.record.save()
        elif result.best_model is None:
            result.best_model = self.ax.best_model()
            self.record.save()
        repeats = int(self.cfg.optimizer.confirm_repeats)
        done = result.confirmation is not None and result.confirmation.status != TrialStatus.RUNNING
        recommended = self._recommended()
        if repeats == 0 or done or recommended is None:
            return
        source, tuned = recommended
        params = self.experiment.params_with(tuned)
        run_id = self.tracker.start_child("confirmation", params, {"trial": "confirmation", "source": source})
        result.confirmation = Confirmation(params=params, source=source, mlflow_run_id=run_id)
        self.record.save()
        self._current = (None, run_id)
        self._doing = "confirming the recommended point"
        self.progress.update(f"confirming {format_params(tuned)} ({source}), {repeats} run(s) ...")
        point = self._measure(f"confirmation ({source})", tuned, params, repeats, point=CONFIRMATION_POINT)
        summary = point.summary()
        for name, value in vars(summary).items():
            setattr(result.confirmation, name, value)
        result.confirmation.status = TrialStatus.FAILED if point.failed else TrialStatus.COMPLETED
        self.record.save()
        self.tracker.finish_child(run_id, result.confirmation, result.confirmation.status)
        self._save_trajectories("confirmation", point)
        self._current = None
        self.progress.log(
            f"confirmed {format_params(tuned)} ({source}): {format_speed(summary.mean_speed_cm_s)}"
            + (f" ± {summary.sem_cm_s:.2f}" if summary.sem_cm_s is not None else "")
            + f" ({reached(summary)} reached)"
        )

    def _recommend_and_confirm_per_slope(self, context: ContextResult) -> None:
        """With a context: the model's gait for each slope of the schedule (the posterior mean's
        maximiser at that slope, from the GP refitted on every trial), then
        ``optimizer.confirm_repeats`` fresh runs of each at its slope. All the recommendations are
        recorded first, so a resume confirms what was recommended and recomputes nothing."""
        if not context.recommendations:
            self._doing = "recommending a gait per slope"
            slopes = recommended_slopes(context.schedule)
            for slope, (tuned, mean, sem) in zip(slopes, self.ax.recommend(slopes, self.result), strict=True):
                context.recommendations.append(ContextRecommendation(slope, tuned, mean, sem))
            self.record.save()
        repeats = int(self.cfg.optimizer.confirm_repeats)
        for k, recommendation in enumerate(context.recommendations):
            if repeats == 0 or recommendation.confirmation is not None:
                continue
            slope, tuned = recommendation.slope_deg, recommendation.params
            params = self.experiment.params_with(tuned)
            run_id = self.tracker.start_child(
                f"confirmation {slope:+g} deg",
                with_slope(params, slope),
                {"trial": "confirmation", "source": "context", "slope_deg": f"{slope:g}"},
            )
            confirmation = Confirmation(params=params, source="context", mlflow_run_id=run_id)
            recommendation.confirmation = confirmation
            self.record.save()
            self._current = (None, run_id)
            self._doing = f"confirming the gait recommended at {slope:+g} deg"
            self.progress.update(f"confirming {format_params(tuned)} at {slope:+g} deg, {repeats} run(s) ...")
            label = f"confirmation at {slope:+g} deg"
            # Seeds distinct from every trial's and from each other slope's confirmation.
            point = self._measure(label, tuned, params, repeats, point=CONFIRMATION_POINT + k, slope_deg=slope)
            summary = point.summary()
            for name, value in vars(summary).items():
                setattr(confirmation, name, value)
            confirmation.status = TrialStatus.FAILED if point.failed else TrialStatus.COMPLETED
            self.record.save()
            self.tracker.finish_child(run_id, confirmation, confirmation.status)
            self._save_trajectories(f"confirmation_slope{slope:+g}", point)
            self._current = None
            self.progress.log(
                f"confirmed {format_params(tuned)} at {slope:+g} deg (context): "
                f"{format_speed(summary.mean_speed_cm_s)}"
                + (f" ± {summary.sem_cm_s:.2f}" if summary.sem_cm_s is not None else "")
                + f" ({reached(summary)} reached)"
            )

    def _experiment_at(self, slope_deg: float | None) -> Experiment:
        """The engines for a slope (None: the run's own): built once, through the backend factory."""
        slope = float(self.cfg.slope) if slope_deg is None else float(slope_deg)
        if slope not in self._experiments:
            cfg = copy.deepcopy(self.cfg)
            cfg.slope = slope
            self._experiments[slope] = Experiment(cfg)
        return self._experiments[slope]

    def _recommended(self) -> tuple[str, dict[str, float]] | None:
        """What is confirmed, and where it comes from: the front's fastest point, else the model's best,
        else the best observed; None when there is none of them."""
        result = self.result
        if result.pareto_front is not None and result.pareto_front.points:
            return "front", result.pareto_front.points[0].params
        if result.best_model is not None:
            return "best_model", result.best_model.params
        if result.best is not None:
            return "best", result.best.params
        return None

    def _measure(
        self,
        label: str,
        shown: Mapping[str, float],
        params: dict[str, float],
        repeats: int,
        point: int,
        on_episode: Callable[[int, EpisodeResult], None] | None = None,
        slope_deg: float | None = None,
    ) -> PointResult:
        """``repeats`` runs of ``params`` (Ctrl-C taken at once, the robot stopped), the live page
        following every tick; ``shown``: the parameters it names; ``slope_deg``: with a context,
        the slope the runs are on (None: the run's ``slope``)."""
        self.live.point_started(label, shown, repeats, self.result.best_so_far())

        def episode_done(k: int, episode: EpisodeResult) -> None:
            if episode.speed_cm_s is None:
                self.live.fault(f"{label}, run {k + 1}: {episode.reason}")
            if on_episode is not None:
                on_episode(k, episode)

        def tick(obs: Observation) -> None:
            self.live.tick(obs.time, obs.red_xy, obs.green_xy)

        # Only a served page reads the ticks: without one, the episode loop skips a call a tick.
        follow = tick if self.live_page is not None else None
        with self.interrupts.interruptible():
            measured = self._experiment_at(slope_deg).evaluate_point(
                params, repeats, point, on_episode=episode_done, on_tick=follow
            )
        return measured

    def _save_trajectories(self, name: str, point: PointResult) -> None:
        folder = self.run_dir / TRAJECTORY_DIR
        folder.mkdir(exist_ok=True)
        arrays = {f"run{k}": e.trajectory[::5] for k, e in enumerate(point.episodes)}  # 10 Hz is plenty
        np.savez_compressed(folder / f"{name}.npz", **arrays)

    def _finish(self) -> None:
        result = self.result
        plots = []
        convergence = self.run_dir / "convergence.png"
        baseline = result.baseline.speed_cm_s if result.baseline else None
        plots.append(convergence_plot(result.trials, result.best_so_far(), baseline, convergence))
        if result.pareto_front is not None:
            plots.append(pareto_plot(result, self.run_dir / "pareto.png"))
        best = result.best
        if best is not None:
            saved = np.load(self.run_dir / TRAJECTORY_DIR / f"trial-{best.index:03d}.npz")
            plots.append(
                trajectory_plot(
                    [saved[k] for k in saved.files],
                    self.experiment.task.goal_xy,
                    self.experiment.task.acceptance_radius_m,
                    f"best trial {best.index}: {format_params(self.ax.tuned(best.params))}",
                    self.run_dir / "best_trajectory.png",
                )
            )
        self.record.save()
        self.ax.save(self.run_dir)
        self.mirror.finish_parent()  # the files above are its artifacts
        for recommendation in result.context.recommendations if result.context else []:
            self.progress.log(describe_recommendation(recommendation))
        confirmation, model = result.confirmation, result.best_model
        factor = result.improvement_factor
        at = "" if result.context is None else f" at {self.cfg.slope:+g} deg"  # the baseline's slope
        self.progress.log(
            f"best observed{at} {format_speed(best.speed_cm_s if best else None)}"
            + (f" ({reached(best)} reached) at {format_params(self.ax.tuned(best.params))}" if best else "")
            + (f"; model's best {format_params(model.params)}" if model else "")
            + (f"; confirmed {format_speed(confirmation.mean_speed_cm_s)}" if confirmation else "")
            + (f" ({confirmation.source})" if confirmation and result.pareto_front else "")
            + (f"; {describe_front(result.pareto_front)}" if result.pareto_front else "")
            + f"; baseline {format_speed(baseline)}"
            + (f" ({reached(result.baseline)} reached)" if result.baseline else "")
            + (f"; improvement {factor:.2f}x" if factor else "")
            + (f" ({result.improvement_note})" if result.improvement_note else "")
            + (f"; prior: {describe_prior(result.prior)}" if result.prior else "")
            + f"; wrote {self.record.path}; MLflow run {result.mlflow_run_id}"
            + (
                f" (not all in MLflow yet: python -m allibot.sync {self.run_dir})"
                if self.tracker.guard.down
                else f", runs page {self.tracker.runs_page}"
            )
        )

    def _stop(self, status: RunStatus, reason: str, parent_status: str) -> None:
        """Keep everything completed: abandon the running trial, save the record, close MLflow.

        The record is saved first; each later step is attempted even if an earlier one
        fails (the tracking server may be the thing that failed), and failures go to the log.
        """
        trial, run_id = self._current or (None, None)
        if trial is not None:
            trial.status, trial.reason = TrialStatus.ABANDONED, reason
        self.record.set_status(status)
        steps: list[Callable[[], object]] = []
        if trial is not None:
            steps.append(lambda: self.ax.abandon(trial.index, reason))
        if run_id:
            steps.append(lambda: self.tracker.kill_child(run_id, reason))
        steps += [lambda: self.ax.save(self.run_dir), lambda: self.tracker.stop_parent(parent_status)]
        for step in steps:
            try:
                step()
            except Exception:
                self._log_traceback()

    def _failed(self, exc: Exception) -> None:
        self._log_traceback()
        what = f"{self._doing}: {describe(exc)}"
        self._stop(RunStatus.FAILED, f"optimizer error: {what}", parent_status="FAILED")
        self.progress.error(
            f"{what} (traceback in {self.run_dir / LOG_FILE}); "
            f"{self.record.used_budget()}/{self.budget} evaluations kept; "
            f"resume with: python -m allibot resume={self.run_dir}"
        )

    def _log_traceback(self) -> None:
        append_traceback(self.run_dir / LOG_FILE)


def with_slope(params: dict[str, float], slope_deg: float | None) -> dict[str, float]:
    """A child run's parameters: with a context, the slope it ran at besides the gait's."""
    return params if slope_deg is None else {**params, "slope_deg": float(slope_deg)}


def trial_tags(index: int, generator: str, slope_deg: float | None) -> dict[str, str]:
    """A trial's child-run tags (the mirror creates the same when it catches up)."""
    tags = {"trial": str(index), "generator": generator}
    return tags if slope_deg is None else {**tags, "slope_deg": f"{slope_deg:g}"}


def describe_recommendation(recommendation: ContextRecommendation) -> str:
    """``slope +2 deg: A_K=30, A_B=24.1, T=3.12 predicted 6.10 cm/s; confirmed 6.02 cm/s ± 0.01 (3/3 reached)``."""
    confirmation = recommendation.confirmation
    done = confirmation is not None and confirmation.status != TrialStatus.RUNNING
    return (
        f"slope {recommendation.slope_deg:+g} deg: {format_params(recommendation.params)} predicted "
        f"{format_speed(recommendation.predicted_speed_cm_s)}"
        + (f"; confirmed {format_speed(confirmation.mean_speed_cm_s)}" if done else "")
        + (f" ± {confirmation.sem_cm_s:.2f}" if done and confirmation.sem_cm_s is not None else "")
        + (f" ({reached(confirmation)} reached)" if done else "")
    )


def run_optimize(
    cfg: DictConfig, run_dir: Path, sweep: str | None = None, progress: Progress | None = None
) -> OptimizationResult:
    return Optimization(cfg, run_dir, progress or Progress(), sweep).run()
