"""The interface every backend implements; episode, gait and guidance see nothing else.

Modelled on LeRobot's robots: the safety limits live here in the base class, so no
backend can command a joint past its collision-free limit or faster than its servo.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from allibot.control.guidance import PDSteering
from allibot.physics.water import water_for
from allibot.robot.geometry import JOINT_NAMES, RobotGeometry

SETTLE_S = 0.4  # simulators let the robot come to rest at the start before the clock starts


def gravity_vector(slope_deg: float, g: float = 9.81) -> np.ndarray:
    """Gravity in the course frame for a course running uphill along +x at ``slope_deg``."""
    a = math.radians(slope_deg)
    return np.array([-g * math.sin(a), 0.0, -g * math.cos(a)])


@dataclass(frozen=True)
class Observation:
    """What the overhead camera (or the simulator standing in for it) reports.

    Positions are in the course frame (m): origin at the start centroid, x towards the
    goal (uphill on a slope), y to the left, in the ground plane.
    """

    time: float  # s since reset
    red_xy: np.ndarray | None  # front marker; None when it is not seen
    green_xy: np.ndarray | None  # rear marker
    tilt_deg: float | None = None  # body tilt from the ground normal, when the backend knows it
    joints_deg: np.ndarray | None = None  # measured joint angles (JOINT_NAMES order), when sensed
    height_m: float | None = None  # height of the root link's centre (simulators; no camera sees it)
    fault: str | None = None  # set when the backend can no longer run the robot (link, camera, markers)
    finite: bool = True  # False once the physics state has diverged


@dataclass(frozen=True)
class ControlCommand:
    """One control tick. Simulators track ``joint_targets_deg``; a robot that runs its own
    gait on board (the hardware) needs only ``error_rad``."""

    joint_targets_deg: np.ndarray  # θ in JOINT_NAMES order
    error_rad: float


class Backend(ABC):
    """Reset to a start pose, apply joint targets, advance time, observe markers, close."""

    name: str = "backend"

    def __init__(
        self,
        geometry: RobotGeometry,
        terrain,
        slope_deg: float,
        start_jitter_m: float = 0.0,
        start_jitter_deg: float = 0.0,
    ) -> None:
        self.geometry = geometry
        self.water = water_for(terrain, geometry)
        self.slope_deg = 0.0 if self.water is not None else slope_deg  # the water surface is level
        # Simulators place the root link's centre here: afloat at its draft, or standing on the ground.
        self.start_height = (
            self.water.equilibrium_height(geometry.total_mass)
            if self.water is not None
            else geometry.link_height + 0.003
        )
        self.jitter_m, self.jitter_rad = start_jitter_m, math.radians(start_jitter_deg)
        self.limits_rad = np.radians(geometry.joint_limits_deg)
        self.max_speed_rad_s = math.radians(geometry.servo["max_speed_deg_s"])
        self._target = np.zeros(len(JOINT_NAMES))
        self._setpoint = np.zeros(len(JOINT_NAMES))

    def reset(self, seed: int) -> Observation:
        """Place the robot at the start, standing, joints at zero. ``seed`` draws the start jitter."""
        self._target[:] = 0.0
        self._setpoint[:] = 0.0
        return self._reset(np.random.default_rng(seed))

    def start_pose(self, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Root position (x, y) and yaw that put the marker centroid at the jittered start."""
        start = rng.uniform(-self.jitter_m, self.jitter_m, 2)
        yaw = rng.uniform(-self.jitter_rad, self.jitter_rad)
        offset = self.geometry.marker_centroid_in_root
        c, s = math.cos(yaw), math.sin(yaw)
        return start - np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]]), yaw

    def apply(self, command: ControlCommand) -> None:
        """Take the tick's command; joint targets are clipped to the collision-free limits."""
        self._target = np.clip(np.radians(command.joint_targets_deg), -self.limits_rad, self.limits_rad)
        self._on_command(command)

    def advance(self, duration: float) -> Observation:
        """Run for ``duration`` seconds, the servo setpoints slewing at most at servo speed."""
        step = self.max_speed_rad_s * duration
        self._setpoint += np.clip(self._target - self._setpoint, -step, step)
        return self._advance(duration, self._setpoint)

    def begin(self, gait_name: str, params: Mapping[str, float], steering: PDSteering) -> None:  # noqa: B027
        """A run starts (after ``reset``). A robot that runs its gait on board gets it here."""

    def end(self) -> None:  # noqa: B027 - optional hook
        """The run ended (goal, timeout, flip ...): stop the robot."""

    def emergency_stop(self) -> None:  # noqa: B027 - optional hook
        """Ctrl-C or a fault: servos to the safe pose before anything else happens."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the engine or the link."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # Engine side -------------------------------------------------------------------------
    @abstractmethod
    def _reset(self, rng: np.random.Generator) -> Observation: ...

    @abstractmethod
    def _advance(self, duration: float, setpoint_rad: np.ndarray) -> Observation: ...

    def _on_command(self, command: ControlCommand) -> None:  # noqa: B027 - optional hook
        """Backends that need more than joint targets (the hardware link) read them here."""
