"""How a hobby servo follows its set-point, beyond what the engines' position actuators model.

The engines model each servo as a stiff, torque-limited position loop (``robot.servo``:
``kp_nm_per_rad``, ``damping_ratio``, ``stall_torque_nm``) that starts tracking a new
set-point at once. A real HK-15328D does not: its potentiometer loop has a bandwidth of a
few hertz and ignores set-point changes smaller than its deadband (about 1° for cheap
analog servos). ``ServoResponse`` turns the commanded set-points into the ones the
engine's position loop tracks:

- ``deadband_deg``: a joint's tracked set-point moves only when the command differs from
  it by more than this (0: every change is followed);
- ``lag_s``: first-order lag of the tracked set-point, time constant τ in seconds (0: none).

With both at 0 the commanded set-points pass through unchanged. Every simulation backend applies it the same way
(``SimulatorBackend.advance``), so the keys mean the same thing on every engine.
"""

from __future__ import annotations

import math

import numpy as np


class ServoResponse:
    """Per-joint deadband, then a first-order lag, advanced once per control period."""

    def __init__(self, lag_s: float, deadband_deg: float, joints: int) -> None:
        self.lag_s = float(lag_s)
        self.deadband_rad = math.radians(float(deadband_deg))
        self.held = np.zeros(joints)  # the set-point after the deadband
        self.tracked = np.zeros(joints)  # after the lag: what the position loop follows

    def reset(self) -> None:
        self.held[:] = 0.0
        self.tracked[:] = 0.0

    def follow(self, setpoint_rad: np.ndarray, duration: float) -> np.ndarray:
        """The set-points the engine tracks over the next ``duration`` seconds."""
        moved = np.abs(setpoint_rad - self.held) > self.deadband_rad
        self.held[moved] = setpoint_rad[moved]
        if self.lag_s > 0:
            # Exact discretisation of dx/dt = (held − x) / τ over the period.
            self.tracked += (1.0 - math.exp(-duration / self.lag_s)) * (self.held - self.tracked)
        else:
            self.tracked[:] = self.held
        return self.tracked.copy()
