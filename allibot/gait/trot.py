"""Trot with body undulation: thesis eqs. 4 (hips), 6 (knees) and 5 (body)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from allibot.gait.base import BODY, HIP, KNEE, N_BODY, SIDE_SIGN, Gait, JointTargets, SteeringOffsets
from allibot.gait.cycloid import cycloid

BODY_INDEX = np.arange(N_BODY)  # i − 1 of eq. 5, head to tail


def hip_stroke(u: float) -> float:
    """Hip 1 and 2 curve, normalised to [-1, 1], at cycle fraction u = t/T ∈ [0, 1).

    Cycloidal rise -1 → +1 over [0, 1/6), hold, fall +1 → -1 over [1/2, 2/3), hold.
    For the left legs a positive hip angle swings the foot backwards, so leg 1 pushes
    (stance) during [0, 1/6) and swings forward during [1/2, 2/3).
    """
    if u < 1 / 6:
        return 2.0 * cycloid(6.0 * u) - 1.0
    if u < 1 / 2:
        return 1.0
    if u < 2 / 3:
        return 2.0 * (1.0 - cycloid(6.0 * (u - 1 / 2))) - 1.0
    return -1.0


def knee_lift(u: float) -> float:
    """Knee 1 lift, normalised to [0, 1] (0 = foot down), at cycle fraction u.

    Down over [11/12, 1) ∪ [0, 1/4), rising over [1/4, 5/12), up, lowering over [3/4, 11/12):
    the foot is down for its stance stroke and up for its swing.
    """
    if u < 1 / 4:
        return 0.0
    if u < 5 / 12:
        return cycloid(6.0 * (u - 1 / 4))
    if u < 3 / 4:
        return 1.0
    if u < 11 / 12:
        return 1.0 - cycloid(6.0 * (u - 3 / 4))
    return 0.0


class TrotGait(Gait):
    """Diagonal pairs (1, 4) and (2, 3) alternate; the body wave is eq. 5 with a phase (``gait=trot``).

    **Parameters** (``gait.params``): ``A_H`` hip amplitude, ``A_K`` knee lift, ``A_B``
    body-joint amplitude (deg); ``T`` period (s); ``phase_lag`` Δφ between body joints and
    ``body_phase`` the body wave's shift against the leg cycle (cycles). The baseline's
    ``body_phase`` comes from the physics of the girdles (docs/gait.md): with the standing
    wave (Δφ = 0) the front and rear girdles rotate so that each stance leg's shoulder or
    hip moves forward while its foot is planted, lengthening the stride.

    **Steering**: γ_B is added to every body joint, γ_L to every hip.
    """

    name = "trot"
    param_names = ("A_H", "A_K", "A_B", "T", "phase_lag", "body_phase")
    angles = {"A_H": HIP, "A_K": KNEE, "A_B": BODY}

    def targets(self, t: float, params: Mapping[str, float], offsets: SteeringOffsets) -> JointTargets:
        a_h, a_k, a_b, period = params["A_H"], params["A_K"], params["A_B"], params["T"]
        u = self.phase(t, period) / period
        h = a_h * hip_stroke(u)
        # Hips 3, 4 mirror hips 1, 2; with the right hips' opposite sense this makes (1, 4)
        # and (2, 3) stroke together.
        front, rear = h + offsets.leg, -h + offsets.leg
        hip = np.array([front, front, rear, rear])
        # SIDE_SIGN * A_K * [lift, 1 − lift, 1 − lift, lift], element by element in floats (the
        # same values, a fraction of the time of four small arrays each tick).
        lift = knee_lift(u)
        down, up = a_k * lift, a_k * (1.0 - lift)
        knee = np.array([SIDE_SIGN[0] * down, SIDE_SIGN[1] * up, SIDE_SIGN[2] * up, SIDE_SIGN[3] * down])
        body = body_wave(t, a_b, period, params["phase_lag"], params["body_phase"]) + offsets.body
        return JointTargets(body=body, hip=hip, knee=knee)


def body_wave(t: float, amplitude: float, period: float, phase_lag: float, phase: float) -> np.ndarray:
    """Eq. 5 without the offset: A_B sin(2π(t/T + phase) + 2π Δφ (i − 1)), i = 1..4 head to tail."""
    return amplitude * np.sin(2.0 * math.pi * (t / period + phase) + 2.0 * math.pi * phase_lag * BODY_INDEX)
