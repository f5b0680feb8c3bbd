"""One run from the start to the goal under line-of-sight guidance: the objective's sample.

End conditions, and what each yields (docs/episode.md):
- ``reached``: the marker centroid came within ``acceptance_radius_m`` of the goal;
  speed = ‖x_o − x_g‖ / T_tr (thesis 6.3).
- ``timeout``: no goal within ``timeout_s``; speed = progress along the course / timeout,
  floored at 0, so a slow gait still ranks below a faster one.
- ``flipped`` (tilt past ``flip_tilt_deg``) and ``left_arena`` (beyond the arena's side or
  behind the start): speed 0, the worst a gait can do.
- ``failed``: the physics diverged (NaN) or the backend lost the robot; no speed. The
  optimizer marks such a trial failed rather than inventing a number.

Every run also says what its servos spent (the backend's ``servo_energy``), how far it moved
along the course, and the cost of transport of that displacement (``allibot/physics/energy.py``);
a failed run has no energy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from allibot.backends.base import Backend
from allibot.config.schema import GuidanceConfig, RobotConfig, TaskConfig
from allibot.control.guidance import PDSteering, bearing_error
from allibot.core.errors import BackendFault
from allibot.core.interfaces import ControlCommand, EpisodeStatus, Observation
from allibot.gait.base import Gait
from allibot.physics.energy import ServoEnergy, cost_of_transport


@dataclass(frozen=True)
class EpisodeResult:
    status: EpisodeStatus
    speed_cm_s: float | None
    travel_time_s: float
    reason: str = ""
    trajectory: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)  # t, x_c, y_c
    # From x_o to the last centroid seen, along the course (start → goal), m; negative backwards.
    displacement_m: float | None = None
    energy: ServoEnergy = ServoEnergy.not_measured("the run failed")
    cost_of_transport: float | None = None  # electrical energy / (m g displacement)

    @property
    def reached_goal(self) -> bool:
        return self.status == EpisodeStatus.REACHED

    @property
    def outcome(self) -> str:
        """``"<status>: <reason>"``, as the record lists a run that ended with a reason."""
        return f"{self.status}: {self.reason}"


@dataclass(frozen=True)
class Task:
    goal_distance_m: float
    acceptance_radius_m: float
    timeout_s: float
    control_hz: float
    arena_half_width_m: float
    flip_tilt_deg: float

    goal_bearing_deg: float = 0.0

    @property
    def goal_xy(self) -> np.ndarray:
        """The goal in the course frame: ``goal_distance_m`` from the start, at ``goal_bearing_deg`` (left +)."""
        b = math.radians(self.goal_bearing_deg)
        return self.goal_distance_m * np.array([math.cos(b), math.sin(b)])


def run_episode(
    backend: Backend,
    gait: Gait,
    params: Mapping[str, float],
    steering: PDSteering,
    task: Task,
    seed: int,
    on_tick: Callable[[Observation], None] | None = None,
) -> EpisodeResult:
    """Reset, then walk until an end condition. Never raises for what the robot does."""
    steering.reset()
    try:
        obs = backend.reset(seed)
        if obs.fault or obs.red_xy is None or obs.green_xy is None:
            return EpisodeResult(EpisodeStatus.FAILED, None, 0.0, obs.fault or "markers not visible at the start")
        backend.begin(gait.name, params, steering)
        return _walk(backend, gait, params, steering, task, obs, on_tick)
    except BackendFault as fault:
        return EpisodeResult(EpisodeStatus.FAILED, None, 0.0, str(fault))
    except KeyboardInterrupt:
        backend.emergency_stop()  # before anything else
        raise
    finally:
        backend.end()


def _walk(
    backend: Backend,
    gait: Gait,
    params: Mapping[str, float],
    steering: PDSteering,
    task: Task,
    obs: Observation,
    on_tick: Callable[[Observation], None] | None,
) -> EpisodeResult:
    dt = 1.0 / task.control_hz
    goal = task.goal_xy
    start = 0.5 * (obs.red_xy + obs.green_xy)
    distance = float(np.linalg.norm(goal - start))
    course = (goal - start) / distance  # the unit vector start → goal, the same every tick
    trajectory = [(0.0, *start)]
    max_ticks = math.ceil(task.timeout_s * task.control_hz) + 1  # a backend clock that stalls cannot hang us
    for tick in range(max_ticks + 1):
        # The centroid once per tick: the end conditions, the trajectory and the guidance read it.
        seen = obs.red_xy is not None and obs.green_xy is not None
        centroid = 0.5 * (obs.red_xy + obs.green_xy) if seen else None
        if tick and obs.finite and centroid is not None:  # the start is already the first point
            trajectory.append((obs.time, float(centroid[0]), float(centroid[1])))
        end = _end_condition(obs, centroid, goal, start, course, task, overdue=tick >= max_ticks)
        if end is not None:
            status, reason = end
            elapsed = round(obs.time, 6)
            if status == EpisodeStatus.FAILED:
                # A diverged state's forces are no measurement: a failed run has no energy either.
                return EpisodeResult(status, None, elapsed, reason, np.array(trajectory))
            displacement = float(np.dot(np.array(trajectory[-1][1:]) - start, course))  # progress along it
            if status == EpisodeStatus.REACHED:
                speed = 100.0 * distance / elapsed
            elif status == EpisodeStatus.TIMEOUT:
                speed = 100.0 * max(displacement, 0.0) / elapsed
            else:
                speed = 0.0
            energy = backend.servo_energy()
            cost = cost_of_transport(energy.electrical_energy_j, backend.geometry.total_mass, displacement)
            return EpisodeResult(status, speed, elapsed, reason, np.array(trajectory), displacement, energy, cost)
        error = bearing_error(obs.red_xy, obs.green_xy, centroid, goal)
        offsets = steering.update(error, dt)
        targets = gait.targets(tick * dt, params, offsets).as_degrees()
        backend.apply(ControlCommand(joint_targets_deg=targets, error_rad=error))
        obs = backend.advance(dt)
        if on_tick is not None:
            on_tick(obs)
    raise AssertionError("unreachable: the last tick is overdue")


def _end_condition(
    obs: Observation,
    centroid: np.ndarray | None,
    goal: np.ndarray,
    start: np.ndarray,
    course: np.ndarray,
    task: Task,
    overdue: bool,
) -> tuple[EpisodeStatus, str] | None:
    """``centroid``: of ``obs``'s markers, None when one is not seen; ``course``: the unit vector start → goal."""
    if obs.fault:
        return EpisodeStatus.FAILED, obs.fault
    if not obs.finite:
        return EpisodeStatus.FAILED, f"physics diverged (non-finite state) at t={obs.time:.2f} s"
    if centroid is None:
        return EpisodeStatus.FAILED, f"marker lost at t={obs.time:.2f} s"
    if obs.tilt_deg is not None and obs.tilt_deg > task.flip_tilt_deg:
        return EpisodeStatus.FLIPPED, f"body tilted {obs.tilt_deg:.0f} deg at t={obs.time:.2f} s"
    to_goal = centroid - goal
    if math.sqrt(to_goal.dot(to_goal)) <= task.acceptance_radius_m:  # np.linalg.norm's own arithmetic
        return EpisodeStatus.REACHED, ""
    moved = centroid - start
    along = float(moved.dot(course))
    across = float(course[0]) * float(moved[1]) - float(course[1]) * float(moved[0])
    if abs(across) > task.arena_half_width_m or along < -task.arena_half_width_m:
        return (
            EpisodeStatus.LEFT_ARENA,
            f"centroid at ({centroid[0]:.2f}, {centroid[1]:.2f}) m at t={obs.time:.2f} s",
        )
    if obs.time >= task.timeout_s or overdue:
        return EpisodeStatus.TIMEOUT, f"goal not reached in {task.timeout_s:g} s"
    return None


def steering_for(guidance: GuidanceConfig, robot: RobotConfig, params: Mapping[str, float]) -> PDSteering:
    """The PD steering with its saturation margins A_max − A for these gait parameters."""
    return PDSteering(
        kp_body=guidance.kp_body,
        kd_body=guidance.kd_body,
        kp_leg=guidance.kp_leg,
        kd_leg=guidance.kd_leg,
        saturation_slope=guidance.saturation_slope,
        body_margin=robot.body_joint_limit_deg - params.get("A_B", 0.0),
        leg_margin=robot.leg.hip_limit_deg - params.get("A_H", 0.0),
    )


def task_from(task: TaskConfig) -> Task:
    return Task(**{k: getattr(task, k) for k in Task.__dataclass_fields__})
