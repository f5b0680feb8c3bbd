"""The one component the optimization measures through: a point in, its runs out."""

from __future__ import annotations

from collections.abc import Callable

from allibot.env.episode import EpisodeResult
from allibot.env.experiment import Experiment, PointResult
from allibot.optim.interrupts import DeferredInterrupts
from allibot.tracking.events import EpisodeFinished, Listeners, Point


class Measurer:
    """The one component the procedure measures through: a ``Point`` in, its ``PointResult`` out.

    **Arguments**: ``slope_deg`` the run's own slope (``slope``, deg), ``experiment`` its
    engines (the baseline's), ``experiment_at`` builds the engines of another slope (with
    ``optimizer.context``, when a point first runs there), ``interrupts`` and ``listeners``.

    **Promise** ``measure(point)``: ``point.repeats`` runs of the point's parameters (the
    baseline's with the tuned names replaced) at its slope, seeded by ``point.seed_point``, as
    ``Experiment.evaluate_point`` runs them; the end of each run (``episode_finished``) and
    every tick go to ``listeners``. Ctrl-C cuts the runs short with the robot stopped and is
    raised here. ``close()`` releases every slope's engines.
    """

    def __init__(
        self,
        slope_deg: float,
        experiment: Experiment,
        experiment_at: Callable[[float], Experiment],
        interrupts: DeferredInterrupts,
        listeners: Listeners,
    ) -> None:
        """``experiment``: the engines of the run's own slope ``slope_deg``, the baseline's;
        ``experiment_at``: builds the engines for another slope."""
        self.slope_deg, self.experiment, self.interrupts, self.listeners = (
            slope_deg,
            experiment,
            interrupts,
            listeners,
        )
        self._build = experiment_at
        self._experiments: dict[float, Experiment] = {slope_deg: experiment}

    @property
    def baseline_params(self) -> dict[str, float]:
        return self.experiment.baseline_params

    def params_with(self, tuned: dict[str, float]) -> dict[str, float]:
        return self.experiment.params_with(tuned)

    def measure(self, point: Point, on_episode: Callable[[EpisodeResult], None] | None = None) -> PointResult:
        """``on_episode``: called with each run as it ends, retried ones included, before the listeners."""

        def episode_done(k: int, episode: EpisodeResult) -> None:
            if on_episode is not None:
                on_episode(episode)
            self.listeners.episode_finished(EpisodeFinished(point, k, episode.speed_cm_s, episode.reason))

        with self.interrupts.interruptible():
            return self._experiment_at(point.slope_deg).evaluate_point(
                self.params_with(point.tuned),
                point.repeats,
                point.seed_point,
                on_episode=episode_done,
                on_tick=self.listeners.on_tick,
            )

    def _experiment_at(self, slope_deg: float | None) -> Experiment:
        slope = self.slope_deg if slope_deg is None else float(slope_deg)
        if slope not in self._experiments:
            self._experiments[slope] = self._build(slope)
        return self._experiments[slope]

    def close(self) -> None:
        for experiment in self._experiments.values():
            experiment.close()
