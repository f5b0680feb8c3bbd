"""The types the layers exchange: what the robot reports, what it is told, how a run ended.

Every layer may read them (they sit at the bottom): the backends produce observations and
take commands, the episode ends runs with a status, the optimizer's live page shows ticks.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np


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


class OnboardSteering(Protocol):
    """The steering a robot running its gait on board is given at ``begin`` (``PDSteering`` is one)."""

    kp_body: float  # deg of body offset per deg of error
    kd_body: float  # deg of body offset per deg/s of error rate
    kp_leg: float
    kd_leg: float
    saturation_slope: float  # k of the saturation (A_max − A) tanh(k u / 2)
    body_margin: float  # deg, A_B,max − A_B: the body offset saturates there
    leg_margin: float  # deg, A_H,max − A_H


class EpisodeStatus(StrEnum):
    """How a run ended (docs/episode.md); the record stores the value."""

    REACHED = "reached"  # the marker centroid came within the acceptance radius of the goal
    TIMEOUT = "timeout"  # no goal within the timeout
    FLIPPED = "flipped"  # the body tilted past the flip angle
    LEFT_ARENA = "left_arena"  # beyond the arena's side, or behind the start
    FAILED = "failed"  # the physics diverged or the backend lost the robot: no speed
