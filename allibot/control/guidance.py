"""Line-of-sight guidance and PD steering (thesis 5.5-5.6, as docs/design.md (3.6) reads it).

Heading θ̄ from the green (rear) to the red (front) marker, bearing φ from the marker
centroid to the goal, error e = wrap(φ − θ̄): positive when the goal lies to the left
(counter-clockwise). PD on e (eqs. 7-8) gives the body and leg offsets; eqs. 9-10's
one-sided sigmoid is replaced by its odd intent,

    γ = (A_max − A) · (2 / (1 + exp(−k·u)) − 1) = (A_max − A) · tanh(k·u / 2),

so the offset steers both ways and amplitude + |offset| never exceeds A_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from allibot.gait.base import SteeringOffsets


def wrap_angle(angle: float) -> float:
    """Wrap radians to [-π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def heading_and_centroid(red_xy: np.ndarray, green_xy: np.ndarray) -> tuple[float, np.ndarray]:
    """θ̄ = atan2(x_a − x_b) and x_c = (x_a + x_b) / 2, from the front (red) and rear (green) markers."""
    d = np.asarray(red_xy, float) - np.asarray(green_xy, float)
    return math.atan2(d[1], d[0]), 0.5 * (np.asarray(red_xy, float) + np.asarray(green_xy, float))


def error_angle(red_xy: np.ndarray, green_xy: np.ndarray, goal_xy: np.ndarray) -> float:
    """e = wrap(φ − θ̄) in radians (section 6.3's sign; eq. 11's '+' is a misprint)."""
    red, green = np.asarray(red_xy, float), np.asarray(green_xy, float)
    return bearing_error(red, green, 0.5 * (red + green), np.asarray(goal_xy, float))


def bearing_error(red_xy: np.ndarray, green_xy: np.ndarray, centroid: np.ndarray, goal_xy: np.ndarray) -> float:
    """``error_angle`` from float arrays and their centroid already at hand: the control loop's
    per-tick form, in plain floats (the same arithmetic, a fraction of the time)."""
    heading = math.atan2(float(red_xy[1]) - float(green_xy[1]), float(red_xy[0]) - float(green_xy[0]))
    bearing = math.atan2(float(goal_xy[1]) - float(centroid[1]), float(goal_xy[0]) - float(centroid[0]))
    return wrap_angle(bearing - heading)


def saturate(u: float, bound: float, slope: float) -> float:
    """Bounded odd saturation: |result| < bound, result ≈ bound·slope·u/2 near 0."""
    return max(bound, 0.0) * math.tanh(slope * u / 2.0)


@dataclass
class PDSteering:
    """PD on the error angle (degrees) into γ_B and γ_L, each saturated to its free margin.

    ``body_margin`` = A_B,max − A_B and ``leg_margin`` = A_H,max − A_H are fixed per run.
    Positive offsets turn the robot left (counter-clockwise), like a positive error.
    """

    kp_body: float
    kd_body: float
    kp_leg: float
    kd_leg: float
    saturation_slope: float
    body_margin: float
    leg_margin: float
    _previous_error: float | None = None

    def reset(self) -> None:
        self._previous_error = None

    def update(self, error_rad: float, dt: float) -> SteeringOffsets:
        e = math.degrees(error_rad)
        # A wrap across ±180° is not a real rate: take the shortest change. No time between
        # two errors (the same camera frame twice, on the robot): no rate either.
        de = 0.0 if self._previous_error is None or dt <= 0 else wrap_angle_deg(e - self._previous_error) / dt
        self._previous_error = e
        u_body = self.kp_body * e + self.kd_body * de
        u_leg = self.kp_leg * e + self.kd_leg * de
        return SteeringOffsets(
            body=saturate(u_body, self.body_margin, self.saturation_slope),
            leg=saturate(u_leg, self.leg_margin, self.saturation_slope),
        )


def wrap_angle_deg(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0
