"""The optimization's terminal lines, as a subscriber of its events."""

from __future__ import annotations

from collections.abc import Callable

from allibot.core.progress import Progress
from allibot.record.results import RESULT_FILE, OptimizationResult, RunStatus
from allibot.tracking import messages
from allibot.tracking.events import (
    EpisodeFinished,
    PointFinished,
    PointStarted,
    RunListener,
    RunStarted,
    RunStopped,
)
from allibot.tracking.messages import Plan


class ProgressLines(RunListener):
    """``runs_page``: the MLflow page of the run, None while MLflow has not caught up (asked when the
    run finishes); ``live_url``: the live page's address, if one is served."""

    def __init__(
        self, progress: Progress, plan: Plan, runs_page: Callable[[], str | None], live_url: str | None
    ) -> None:
        self.progress, self.plan, self.runs_page, self.live_url = progress, plan, runs_page, live_url
        self._announced = False

    def announce(self, result: OptimizationResult) -> None:
        """The first line of a new run, said before the run starts (while its parts are still built)."""
        self.progress.log(messages.started(result, self.plan))
        self._announced = True

    def run_started(self, event: RunStarted) -> None:
        result = event.result
        if event.resumed:
            self.progress.log(messages.resumed(self.plan, event.used))
        elif not self._announced:
            self.progress.log(messages.started(result, self.plan))
        if result.prior is not None:
            self.progress.log(messages.prior_line(result.prior))
        if self.live_url is not None:
            self.progress.log(messages.live_page(self.live_url))

    def point_started(self, event: PointStarted) -> None:
        if (line := messages.measuring(event.point, self.plan.budget)) is not None:
            self.progress.update(line)

    def episode_finished(self, event: EpisodeFinished) -> None:
        if (line := messages.episode(event.point, self.plan.budget, event.run, event.speed_cm_s)) is not None:
            self.progress.update(line)

    def point_finished(self, event: PointFinished) -> None:
        self.progress.log(messages.measured(event.point, event.entry, event.result, self.plan.budget))

    def run_finished(self, result: OptimizationResult) -> None:
        for recommendation in result.context.recommendations if result.context else []:
            self.progress.log(messages.recommendation(recommendation))
        record = self.plan.run_dir / RESULT_FILE
        self.progress.log(messages.summary(result, self.plan, record, self.runs_page()))

    def run_stopped(self, event: RunStopped) -> None:
        if event.status == RunStatus.INTERRUPTED:
            self.progress.log(messages.interrupted(self.plan, event.used))
        else:
            self.progress.error(messages.failed(self.plan, event.error or event.reason, event.used))
