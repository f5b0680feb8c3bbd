"""``mode=optimize``: the thesis's procedure (chapter 6), recorded trial by trial.

Baseline first (the hand-tuned ``gait.params``, same repeats, attached to the experiment
so it informs the surrogate, outside K_E), then K_E evaluations: K_S Sobol seed points
and the GP with K_A, then the recommended point confirmed by fresh runs. After every
point ``result.json`` is written atomically; the subscribers (MLflow, the live page, the
trajectory files, the figures, the terminal lines: ``allibot.optim.assemble``) hear of
it through ``allibot.tracking.events``. ``resume=<run dir>`` continues from the record;
Ctrl-C abandons the running trial, saves, and says how to resume; an unexpected error
does the same in one line, with the traceback in the run's log.

With ``optimizer.context=slope`` one optimization spans slopes: each trial runs at the
schedule's next slope (``allibot.optim.context``) and the end recommends and confirms a
gait per slope instead of one best (docs/optimizer.md, "Context").
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from allibot.config.schema import AllibotConfig
from allibot.core.errors import EXIT_FAILED, EXIT_INTERRUPTED, append_traceback
from allibot.core.progress import Progress
from allibot.optim.assemble import Parts, assemble
from allibot.optim.context import recommended_slopes, slope_for
from allibot.optim.settings import CONFIRMATION_POINT
from allibot.record.results import (
    GP_GENERATOR,
    LOG_FILE,
    Confirmation,
    ContextRecommendation,
    OptimizationResult,
    PointSummary,
    RunStatus,
    Trial,
    TrialStatus,
)
from allibot.tracking import messages
from allibot.tracking.events import Entry, Kind, Point, PointFinished, PointStarted, RunStarted, RunStopped
from allibot.tracking.messages import Doing, Stage

if TYPE_CHECKING:
    from allibot.env.experiment import PointResult
    from allibot.optim.ax_loop import AxLoop


class Optimization:
    """The procedure over its parts: ``record`` the truth, ``ax`` the optimizer, ``measurer`` the
    runs, ``listeners`` told of every point once the record holds it.

    **Arguments**: the ``Parts`` that ``assemble`` builds from the config, each from its own
    section: the budget K_E (``optimizer.max_evaluations``), the runs per point
    (``optimizer.repeats``) and at the confirmation (``optimizer.confirm_repeats``, 0 skips
    it), ``resume=<run dir>`` to continue a saved run.

    **Promise** ``run()``: the baseline, trials until K_E evaluations are spent, the
    recommendation, then its confirmation (one per slope with ``optimizer.context``). Every
    step is saved to ``result.json`` (docs/results.md; speeds in cm/s) before the subscribers
    hear of it, so a run killed at any instant resumes losing no completed point and
    repeating none.

    **What ends a run**: the confirmation measured (``completed``); Ctrl-C (``interrupted``,
    exit ``EXIT_INTERRUPTED``) or an unexpected error (``failed``, ``EXIT_FAILED``, the
    traceback in ``allibot.log``): the running trial is abandoned, the record saved, and the
    run can be resumed.

    **Override points**: the ``optimizer.*`` keys; a new subscriber is a ``RunListener``
    (``allibot.tracking.events``) added to the list in ``assemble``.
    """

    def __init__(self, parts: Parts) -> None:
        self.record, self.measurer, self.listeners = parts.record, parts.measurer, parts.listeners
        self.interrupts, self.settings, self.resumed = parts.interrupts, parts.settings, parts.resumed
        self.doing = Doing(Stage.STARTING)
        self._build_ax, self._ax = parts.ax, None

    @property
    def ax(self) -> AxLoop:
        """The optimizer, built when first needed: a new run's baseline is measured before it."""
        if self._ax is None:
            self._ax = self._build_ax()
        return self._ax

    @property
    def result(self) -> OptimizationResult:
        return self.record.result

    def run(self) -> OptimizationResult:
        with self.interrupts:
            try:
                self._start()
                if self.result.baseline is None:
                    self._baseline()
                while self.record.used_budget() < self.settings.budget:
                    self.interrupts.checkpoint()
                    self._trial()
                self.interrupts.checkpoint()
                self._recommend()
                for point, attach in self._pending_confirmations():
                    self._confirm(point, attach)
                self._finish()
                return self.result
            except KeyboardInterrupt:
                self._stop(RunStatus.INTERRUPTED, "interrupted (Ctrl-C)")
                raise SystemExit(EXIT_INTERRUPTED) from None
            except Exception as exc:  # anything unexpected: keep the record, say so in one line
                self._log_traceback()
                error = messages.failure(self.doing, exc)
                self._stop(RunStatus.FAILED, f"optimizer error: {error}", error)
                raise SystemExit(EXIT_FAILED) from None
            finally:
                self.measurer.close()
                self.listeners.close()

    def _start(self) -> None:
        if not self.resumed:
            self.listeners.run_started(RunStarted(self.result, False, 0))
            self.record.save()
            return
        self.doing = Doing(Stage.RESUMING)
        abandoned = self.record.abandon_interrupted("interrupted; replaced after resume")
        dropped = self.record.drop_running_confirmations()
        self.listeners.run_started(RunStarted(self.result, True, self.record.used_budget(), abandoned, dropped))
        self.result.status = RunStatus.RUNNING
        if self.result.baseline is not None:
            self.ax.replay(self.result)
        self.record.save()

    def _baseline(self) -> None:
        point = Point(Kind.BASELINE, self.measurer.baseline_params, self.settings.repeats, seed_point=0)
        measured = self._measure(point, None)
        summary = measured.summary()
        self._finished(point, self.record.set_baseline(summary, self.result.baseline_mlflow_run_id), measured)
        self.ax.attach_baseline(summary)  # Ax is first needed here: its line is out (a resume replays it)

    def _trial(self) -> None:
        n = self.record.used_budget() + 1
        context = self.result.context
        slope = slope_for(context.schedule, n) if context is not None else None
        self.doing = Doing(Stage.CHOOSING, number=n)
        index, tuned, node = self.ax.next_trial(slope)
        weight = self._note_prior_weight(index) if node == GP_GENERATOR else None
        point = Point(
            Kind.TRIAL, tuned, self.settings.repeats, index, slope, number=n, generator=node, prior_weight=weight
        )
        trial = self.record.begin_trial(index, tuned, node, slope)
        measured = self._measure(point, trial)
        summary = measured.summary()
        self.ax.tell(index, summary, node, slope)
        self.record.finish(trial, summary)
        self._finished(point, trial, measured)

    def _note_prior_weight(self, index: int) -> float | None:
        """Record the weight the GP gave the prior when it chose trial ``index``."""
        prior, weight = self.result.prior, self.ax.prior_weight()
        if prior is None or weight is None:
            return None
        prior.weight, prior.weights[str(index)] = weight, weight
        return weight

    def _measure(self, point: Point, entry: Trial | Confirmation | None) -> PointResult:
        """The point's runs. The subscribers hear of it first (MLflow gives ``entry`` its run's id), and
        the record is saved before the runs start: a resume finds the run of a point it never saw end."""
        self.doing = Doing(Stage.MEASURING, point, entry if isinstance(entry, Trial) else None)
        self.listeners.point_started(PointStarted(point, entry, self.result))
        self.record.save()
        if entry is None:
            return self.measurer.measure(point)
        return self.measurer.measure(point, functools.partial(self.record.ran, entry))

    def _finished(self, point: Point, entry: Entry, measured: PointResult) -> None:
        self.doing = Doing(Stage.MEASURING, point)  # in the record: a stop leaves it as measured
        trajectories = [episode.trajectory for episode in measured.episodes]
        self.listeners.point_finished(PointFinished(point, entry, trajectories, self.result))

    def _recommend(self) -> None:
        """The model's best point (two objectives: the front, and its fastest point; with a context,
        a gait per slope, all recorded before any is confirmed, so a resume recomputes nothing).

        The highest of many noisy means is biased upward (the winner's curse): the
        confirmed speed is the honest figure for the recommended gait (docs/optimizer.md)."""
        self.doing = Doing(Stage.RECOMMENDING)
        result = self.result
        if result.context is not None:
            if not result.context.recommendations:
                self.doing = Doing(Stage.RECOMMENDING_PER_SLOPE)
                slopes = recommended_slopes(result.context.schedule)
                for slope, (tuned, mean, sem) in zip(slopes, self.ax.recommend(slopes, result), strict=True):
                    result.context.recommendations.append(ContextRecommendation(slope, tuned, mean, sem))
                self.record.save()
        elif self.ax.multi_objective:
            if result.pareto_front is None:
                self.doing = Doing(Stage.FINDING_FRONT)
                result.pareto_front = self.ax.pareto_front(result)
                self.record.save()
        elif result.best_model is None:
            result.best_model = self.ax.best_model()
            self.record.save()

    def _pending_confirmations(self) -> Iterator[tuple[Point, Callable[[Confirmation], None]]]:
        """Each point still to confirm (``optimizer.confirm_repeats`` runs), with where its
        confirmation goes in the record."""
        repeats, result = self.settings.confirm_repeats, self.result
        if repeats == 0:
            return
        if result.context is not None:
            for k, recommendation in enumerate(result.context.recommendations):
                if recommendation.confirmation is None:
                    # Seeds distinct from every trial's and from each other slope's confirmation.
                    seed_point, slope = CONFIRMATION_POINT + k, recommendation.slope_deg
                    point = Point(
                        Kind.CONFIRMATION, recommendation.params, repeats, seed_point, slope, source="context"
                    )
                    yield point, functools.partial(setattr, recommendation, "confirmation")
            return
        done = result.confirmation is not None and result.confirmation.status != TrialStatus.RUNNING
        if not done and (recommended := recommended_point(result)) is not None:
            source, tuned = recommended
            point = Point(Kind.CONFIRMATION, tuned, repeats, CONFIRMATION_POINT, source=source)
            yield point, functools.partial(setattr, result, "confirmation")

    def _confirm(self, point: Point, attach: Callable[[Confirmation], None]) -> None:
        confirmation = Confirmation(
            measurement=PointSummary(params=self.measurer.params_with(point.tuned)), source=point.source
        )
        attach(confirmation)
        measured = self._measure(point, confirmation)
        self.record.finish(confirmation, measured.summary())
        self._finished(point, confirmation, measured)

    def _finish(self) -> None:
        self.result.status = RunStatus.COMPLETED
        self.doing = Doing(Stage.SUMMARY)
        self.record.save()
        self.ax.save(self.record.run_dir)
        self.listeners.run_finished(self.result)

    def _stop(self, status: RunStatus, reason: str, error: str | None = None) -> None:
        """Keep everything completed: abandon the running trial, save the record, tell the subscribers.

        The record is saved first; each later step is attempted even if an earlier one
        fails (the tracking server may be the thing that failed), and failures go to the log.
        """
        trial = self.doing.trial
        if trial is not None:
            trial.status, trial.measurement.reason = TrialStatus.ABANDONED, reason
        self.record.set_status(status)
        steps: list[Callable[[], object]] = [lambda: self.ax.save(self.record.run_dir)]
        if trial is not None:
            steps.insert(0, lambda: self.ax.abandon(trial.index, reason))
        for step in steps:
            try:
                step()
            except Exception:
                self._log_traceback()
        stopped = RunStopped(status, reason, self.record.used_budget(), error)
        self.listeners.run_stopped(stopped, on_error=self._log_traceback)

    def _log_traceback(self) -> None:
        append_traceback(self.record.run_dir / LOG_FILE)


def recommended_point(result: OptimizationResult) -> tuple[str, dict[str, float]] | None:
    """What is confirmed, and where it comes from: the front's fastest point, else the model's best,
    else the best observed; None when there is none of them."""
    if result.pareto_front is not None and result.pareto_front.points:
        return "front", result.pareto_front.points[0].params
    if result.best_model is not None:
        return "best_model", result.best_model.params
    if result.best is not None:
        return "best", result.best.params
    return None


def run_optimize(
    cfg: AllibotConfig, run_dir: Path, sweep: str | None = None, progress: Progress | None = None
) -> OptimizationResult:
    """The optimization, then its videos (``tracking.video``), made after its summary line; the live
    page (``tracking.live``) then stays up ``tracking.live_linger_s`` more, unless Ctrl-C ended the run."""
    progress = progress or Progress()
    parts = assemble(cfg, run_dir, progress, sweep)
    live = parts.live
    try:
        result = Optimization(parts).run()
        parts.videos.make(result)
    except SystemExit as stop:
        if live is not None and stop.code == EXIT_FAILED:
            live.linger("failed", progress)
        raise
    else:
        if live is not None:
            live.linger("finished", progress)
    finally:
        if live is not None:
            live.shutdown()
    return result
