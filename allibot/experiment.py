"""Build backend, gait and task from a composed config, and evaluate one parameter point.

Both ``mode=evaluate`` and the optimizer go through ``Experiment.evaluate_point``, so a
trial means the same thing everywhere.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from allibot.backends import Backend, backend_from_config
from allibot.backends.base import Observation
from allibot.episode import EpisodeResult, run_episode, steering_for, task_from
from allibot.gait.base import Gait
from allibot.results import PointSummary
from allibot.robot.geometry import build_geometry


@dataclass(frozen=True)
class PointResult:
    """The runs of one parameter point: one per repeat, each after its retries.

    ``retried`` holds the failed attempts that were run again. The point is judged only
    on a full set of valid runs: if a repeat failed on its last attempt, the point failed.
    """

    params: dict[str, float]
    episodes: tuple[EpisodeResult, ...]
    retried: tuple[EpisodeResult, ...] = ()
    seconds: float | None = None  # wall time of all the runs, retries and resets included

    @property
    def speeds_cm_s(self) -> list[float | None]:
        return [e.speed_cm_s for e in self.episodes]

    @property
    def valid_speeds(self) -> list[float]:
        return [s for s in self.speeds_cm_s if s is not None]

    @property
    def mean_speed_cm_s(self) -> float | None:
        """Mean over the repeats; None unless every repeat gave a speed (see ``failed``)."""
        return None if self.failed else float(np.mean(self.valid_speeds))

    @property
    def sem_cm_s(self) -> float | None:
        """Standard error of the mean speed (None with fewer than two valid runs)."""
        speeds = self.valid_speeds
        return float(np.std(speeds, ddof=1) / math.sqrt(len(speeds))) if len(speeds) > 1 else None

    @property
    def travel_times_s(self) -> list[float]:
        return [e.travel_time_s for e in self.episodes]

    @property
    def reached_goal(self) -> list[bool]:
        return [e.reached_goal for e in self.episodes]

    @property
    def failed(self) -> bool:
        """A repeat still failed after its retries (or there were no runs)."""
        return not self.episodes or len(self.valid_speeds) < len(self.episodes)

    @property
    def reason(self) -> str:
        return "; ".join(sorted({f"{e.status}: {e.reason}" for e in self.episodes if e.reason}))

    def summary(self) -> PointSummary:
        """What the record keeps of this point."""
        return PointSummary(
            params=self.params,
            speeds_cm_s=self.speeds_cm_s,
            mean_speed_cm_s=self.mean_speed_cm_s,
            sem_cm_s=self.sem_cm_s,
            travel_times_s=self.travel_times_s,
            episode_statuses=[e.status for e in self.episodes],
            reason=self.reason,
            retried_reasons=[f"{e.status}: {e.reason}" for e in self.retried],
            seconds=self.seconds,
        )


def episode_seed(seed: int, point: int, repeat: int, attempt: int = 0) -> int:
    """Independent, reproducible seed per (run seed, point, repeat, retry); first attempts as before."""
    entropy = [seed, point, repeat] + ([attempt] if attempt else [])
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


class Experiment:
    """The task of one run: a backend driven by a gait under guidance, start to goal."""

    def __init__(self, cfg: DictConfig) -> None:
        self.cfg = cfg
        self.geometry = build_geometry(cfg.robot)
        self.gait: Gait = instantiate(cfg.gait.pattern)
        self.task = task_from(cfg.task)
        self.baseline_params: dict[str, float] = {
            k: float(v) for k, v in OmegaConf.to_container(cfg.gait.params, resolve=True).items()
        }
        self.backend: Backend = backend_from_config(cfg, self.geometry)

    def params_with(self, tuned: Mapping[str, float]) -> dict[str, float]:
        """The baseline parameters with the tuned names replaced."""
        return {**self.baseline_params, **{k: float(v) for k, v in tuned.items()}}

    def evaluate_point(
        self,
        params: Mapping[str, float],
        repeats: int,
        point: int,
        on_episode: Callable[[int, EpisodeResult], None] | None = None,
        on_tick: Callable[[Observation], None] | None = None,
    ) -> PointResult:
        """``repeats`` runs of ``params``; a run that fails (physics blow-up, lost link or marker)
        is run again with a fresh seed, up to ``optimizer.max_retries`` times, so the point is
        judged on ``repeats`` valid runs or marked failed. Timeouts and flips are results, not
        failures: they are kept as they are."""
        episodes, retried = [], []
        started = time.monotonic()
        for k in range(repeats):
            for attempt in range(int(self.cfg.optimizer.max_retries) + 1):
                steering = steering_for(self.cfg.guidance, self.cfg.robot, params)
                result = run_episode(
                    self.backend,
                    self.gait,
                    params,
                    steering,
                    self.task,
                    seed=episode_seed(int(self.cfg.seed), point, k, attempt),
                    on_tick=on_tick,  # what the backend sees, each control tick (the live page)
                )
                if on_episode is not None:
                    on_episode(k, result)
                if result.speed_cm_s is not None or attempt == self.cfg.optimizer.max_retries:
                    break
                retried.append(result)
            episodes.append(result)
        return PointResult(dict(params), tuple(episodes), tuple(retried), time.monotonic() - started)

    def close(self) -> None:
        self.backend.close()
