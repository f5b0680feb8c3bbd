"""Build backend, gait and task from a composed config, and evaluate one parameter point.

Both ``mode=evaluate`` and the optimizer go through ``Experiment.evaluate_point``, so a
trial means the same thing everywhere.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from hydra.utils import instantiate

from allibot.backends import Backend, backend_from_config
from allibot.backends.config import BackendConfig, MujocoBackendConfig, RobotBackendConfig, TerrainConfig
from allibot.config.schema import AllibotConfig, GaitConfig, GuidanceConfig, RobotConfig, TaskConfig
from allibot.core.interfaces import Observation
from allibot.env.episode import EpisodeResult, run_episode, steering_for, task_from
from allibot.gait.base import Gait
from allibot.record.results import PointSummary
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
    robot_mass_kg: float | None = None  # the mass each run's cost of transport divides by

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
        return "; ".join(sorted({e.outcome for e in self.episodes if e.reason}))

    def summary(self) -> PointSummary:
        """What the record keeps of this point."""
        work = [e.energy.mechanical_work_j for e in self.episodes]
        electrical = [e.energy.electrical_energy_j for e in self.episodes]
        costs = [e.cost_of_transport for e in self.episodes]
        return PointSummary(
            params=self.params,
            speeds_cm_s=self.speeds_cm_s,
            mean_speed_cm_s=self.mean_speed_cm_s,
            sem_cm_s=self.sem_cm_s,
            travel_times_s=self.travel_times_s,
            episode_statuses=[e.status for e in self.episodes],
            reason=self.reason,
            retried_reasons=[e.outcome for e in self.retried],
            seconds=self.seconds,
            robot_mass_kg=self.robot_mass_kg,
            displacements_m=[e.displacement_m for e in self.episodes],
            mechanical_work_j=work,
            electrical_energy_j=electrical,
            costs_of_transport=costs,
            mean_mechanical_work_j=mean_of_every_run(work),
            mean_electrical_energy_j=mean_of_every_run(electrical),
            mean_cost_of_transport=mean_of_every_run(costs),
            energy_note="; ".join(sorted({e.energy.unmeasured for e in self.episodes if e.energy.unmeasured})),
        )


def mean_of_every_run(values: list[float | None]) -> float | None:
    """The mean, or None when a run has no value (or there are none)."""
    return None if not values or None in values else float(np.mean(values))


def episode_seed(seed: int, point: int, repeat: int, attempt: int = 0) -> int:
    """Independent, reproducible seed per (run seed, point, repeat, retry). A first attempt's
    entropy leaves the retry out, so its seed does not depend on whether retries exist."""
    entropy = [seed, point, repeat] + ([attempt] if attempt else [])
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def workers_for(backend: BackendConfig, workers: int) -> int:
    """Episodes a point runs at once on ``backend``: ``workers`` (``optimizer.workers``), 0 meaning,
    on MuJoCo, one and a half per core of this job's share (all the cores, or ``cores / jobs`` when a
    launcher runs jobs beside it): an episode thread holds the GIL for about a third of each tick,
    its Python, so three threads keep two cores busy where two leave them waiting on each other
    (measured in docs/design.md, "Scale"). A job with one core runs one; PyBullet, which holds
    the GIL while it steps, runs one (threads would only take turns); a robot runs one."""
    if isinstance(backend, RobotBackendConfig):
        return 1
    if workers:
        return workers
    if not isinstance(backend, MujocoBackendConfig):
        return 1
    from allibot.core.cores import cores_per_job

    cores = cores_per_job()
    return cores + cores // 2 if cores > 1 else 1


class Experiment:
    """The task of one run: a backend driven by a gait under guidance, start to goal.

    **Arguments** (keyword only; ``Experiment.of(cfg)`` takes them from the composed config):
    ``robot`` (``robot``), ``terrain`` (``terrain``), ``slope_deg`` (``slope``, deg, uphill
    positive), ``backend`` (``backend``), ``gait`` (``gait``: its ``pattern`` is
    instantiated, its ``params`` are the baseline), ``guidance`` (``guidance``), ``task``
    (``task``: goal, timeout, control rate), ``seed`` (``seed``), ``max_retries``
    (``optimizer.max_retries``) and ``workers`` (engines at once, ``workers_for``).

    **Promise**: ``evaluate_point(params, repeats, point)`` runs ``repeats`` episodes of one
    parameter point and returns a ``PointResult`` (speeds in cm/s, energy in J, wall time in
    s). A failed run (``failed``: physics blow-up, lost link or marker) is run again with a
    fresh seed up to ``max_retries`` times; a timeout, flip or exit from the arena is a
    result, kept as it is. What ends each run is ``allibot/env/episode.py``'s
    (docs/episode.md).

    With ``workers`` > 1 the repeats of a point run at once, each worker on its own engine
    (threads: MuJoCo releases the GIL inside ``mj_step``; a PyBullet client per worker). A
    run's seed depends only on (seed, point, repeat, attempt) and ``reset`` rebuilds the
    engine's state, so the results and their order are those of one worker.

    **Override points**: the config groups (``backend=``, ``gait=``, ``terrain=``,
    ``guidance=``, ``task=``); a new gait is a ``Gait`` subclass named by ``gait.pattern``.
    Call ``close()`` to release the engines.
    """

    def __init__(
        self,
        *,
        robot: RobotConfig,
        terrain: TerrainConfig,
        slope_deg: float,
        backend: BackendConfig,
        gait: GaitConfig,
        guidance: GuidanceConfig,
        task: TaskConfig,
        seed: int,
        max_retries: int,
        workers: int,
    ) -> None:
        """``max_retries``: re-runs of a failed run (``optimizer.max_retries``); ``workers``: engines
        at once (``workers_for``)."""
        self.robot, self.guidance, self.seed, self.max_retries = robot, guidance, seed, max_retries
        self.geometry = build_geometry(robot)
        self.gait: Gait = instantiate(gait.pattern)
        self.task = task_from(task)
        self.baseline_params: dict[str, float] = dict(gait.params)
        self._engine = (backend, terrain, slope_deg, task.control_hz)  # what each worker's backend is built for
        self.backend: Backend = self._new_backend()
        self.workers = workers
        self._backends: list[Backend] = [self.backend]  # one per worker, built when first needed
        self._pool: ThreadPoolExecutor | None = None

    def _new_backend(self) -> Backend:
        backend, terrain, slope_deg, control_hz = self._engine
        return backend_from_config(backend, self.geometry, terrain, slope_deg, control_hz)

    @classmethod
    def of(cls, cfg: AllibotConfig, workers: int | None = None) -> Experiment:
        """The experiment a run's config describes; ``workers`` (None: ``workers_for``) engines at once."""
        return cls(
            robot=cfg.robot,
            terrain=cfg.terrain,
            slope_deg=cfg.slope,
            backend=cfg.backend,
            gait=cfg.gait,
            guidance=cfg.guidance,
            task=cfg.task,
            seed=cfg.seed,
            max_retries=cfg.optimizer.max_retries,
            workers=workers if workers is not None else workers_for(cfg.backend, cfg.optimizer.workers),
        )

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
        failures: they are kept as they are.

        With several workers, ``on_episode`` is called in this thread, in order, as each repeat's
        runs finish, and ``on_tick`` follows one engine's runs only (one robot on the live page)."""
        started = time.monotonic()
        workers = min(self.workers, repeats)
        if workers <= 1:
            runs = [self._repeat(self.backend, params, point, k, on_episode, on_tick) for k in range(repeats)]
        else:
            runs = self._in_parallel(workers, params, point, repeats, on_episode, on_tick)
        episodes = tuple(attempts[-1] for attempts in runs)
        retried = tuple(result for attempts in runs for result in attempts[:-1])
        return PointResult(dict(params), episodes, retried, time.monotonic() - started, self.geometry.total_mass)

    def _repeat(
        self,
        backend: Backend,
        params: Mapping[str, float],
        point: int,
        k: int,
        on_episode: Callable[[int, EpisodeResult], None] | None,
        on_tick: Callable[[Observation], None] | None,
    ) -> list[EpisodeResult]:
        """Repeat ``k``: its first run, then its retries while it fails; every attempt, in order."""
        attempts = []
        for attempt in range(self.max_retries + 1):
            steering = steering_for(self.guidance, self.robot, params)
            result = run_episode(
                backend,
                self.gait,
                params,
                steering,
                self.task,
                seed=episode_seed(self.seed, point, k, attempt),
                on_tick=on_tick,  # what the backend sees, each control tick (the live page)
            )
            attempts.append(result)
            if on_episode is not None:
                on_episode(k, result)
            if result.speed_cm_s is not None:
                break
        return attempts

    def _in_parallel(
        self,
        workers: int,
        params: Mapping[str, float],
        point: int,
        repeats: int,
        on_episode: Callable[[int, EpisodeResult], None] | None,
        on_tick: Callable[[Observation], None] | None,
    ) -> list[list[EpisodeResult]]:
        """The repeats in order on ``workers`` threads, each taking a free engine; ``on_episode``
        hears of them in order, as they finish. Ctrl-C stops every worker at its next tick (each
        engine's run ends through ``run_episode``'s own stop) before it is raised here."""
        while len(self._backends) < workers:
            self._backends.append(self._new_backend())
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.workers, thread_name_prefix="episodes")
        free: queue.SimpleQueue[Backend] = queue.SimpleQueue()
        for backend in self._backends[:workers]:
            free.put(backend)
        stop = threading.Event()

        def repeat(k: int) -> list[EpisodeResult]:
            backend = free.get()  # as many engines as threads: one is always free

            def tick(obs: Observation) -> None:
                if stop.is_set():
                    raise KeyboardInterrupt  # into run_episode, which stops this engine's run
                if on_tick is not None and backend is self.backend:  # one robot on the live page
                    on_tick(obs)

            try:
                return self._repeat(backend, params, point, k, None, tick)
            finally:
                free.put(backend)

        futures = [self._pool.submit(repeat, k) for k in range(repeats)]
        runs = []
        try:
            for k, future in enumerate(futures):
                runs.append(future.result())
                for result in runs[-1]:
                    if on_episode is not None:
                        on_episode(k, result)
        except BaseException:
            stop.set()
            for future in futures:
                future.cancel() or future.exception()  # wait: no engine is left running after we return
            raise
        return runs

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
        for backend in self._backends:
            backend.close()
