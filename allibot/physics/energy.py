"""What the 12 servos spend in a run: mechanical work, an electrical estimate, the cost of transport.

Every simulation engine hands the meter, once per control period, each physics step's servo
output torque τ (N·m) and joint velocity ω (rad/s); the meter integrates (docs/episode.md,
"Energy"):

- mechanical work W = Σ_joints Σ_steps max(τ·ω, 0)·dt: only positive power counts, as a
  hobby servo's H-bridge brakes a back-driven motor instead of recovering its energy;
- electrical energy E = Σ_joints Σ_steps V·(I_idle + |τ| / k_t)·dt, the servo model of
  ``robot.servo`` (``supply_voltage_v``, ``stall_current_a``, ``idle_current_a``), with
  k_t = stall_torque / (stall_current − idle_current) so that a stalled servo draws its
  stall current. Holding a load costs current though it does no work, so E > 0 standing still;
- cost of transport E / (m·g·d), dimensionless, over the run's displacement d along the course.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

STANDARD_GRAVITY_M_S2 = 9.81  # the weight in the cost of transport is m·g on level ground, on any slope
# Below this displacement a cost of transport says more about the centroid's wobble over a gait
# cycle than about transport (and tends to infinity): it is null instead.
MIN_TRANSPORT_DISTANCE_M = 0.01


@dataclass(frozen=True)
class ServoEnergy:
    """The servos' energy since a run's clock started; both None where the backend cannot measure it."""

    mechanical_work_j: float | None
    electrical_energy_j: float | None
    unmeasured: str = ""  # why they are None

    @classmethod
    def not_measured(cls, reason: str) -> ServoEnergy:
        return cls(None, None, reason)


class ServoRatings(Protocol):
    """The electrical ratings of one servo, as ``robot.servo`` gives them (``ServoConfig`` is one)."""

    supply_voltage_v: float  # V
    stall_torque_nm: float  # N·m at the output shaft
    stall_current_a: float  # A drawn stalled
    idle_current_a: float  # A drawn holding position with no load


@dataclass(frozen=True)
class ServoElectricalModel:
    """One servo on the supply rail: I = I_idle + |τ| / k_t at ``supply_voltage_v``."""

    supply_voltage_v: float
    idle_current_a: float
    torque_constant_nm_per_a: float  # k_t, at the output shaft (gearbox included)

    @classmethod
    def of(cls, servo: ServoRatings) -> ServoElectricalModel:
        """From ``robot.servo`` (``RobotGeometry.servo``): k_t from the stall torque and stall current."""
        idle = float(servo.idle_current_a)
        return cls(
            supply_voltage_v=float(servo.supply_voltage_v),
            idle_current_a=idle,
            torque_constant_nm_per_a=float(servo.stall_torque_nm) / (float(servo.stall_current_a) - idle),
        )


class ServoEnergyMeter:
    """Integrates the servos' power over a run, a control period's physics steps at a time."""

    def __init__(self, model: ServoElectricalModel, servos: int) -> None:
        self.model = model
        self.servos = servos
        self._torque = np.zeros((0, servos))
        self._velocity = np.zeros((0, servos))
        self.reset()

    def reset(self) -> None:
        self._positive_work_j = 0.0
        self._torque_impulse_nms = 0.0  # ∫ Σ|τ| dt: the current above idle is this / k_t
        self._seconds = 0.0

    def buffers(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """(steps, servos) arrays for a period's τ and ω, row k for physics step k; reused between calls
        (the engine writes into them every step, so they are not allocated every period)."""
        if len(self._torque) != steps:
            self._torque, self._velocity = np.zeros((steps, self.servos)), np.zeros((steps, self.servos))
        return self._torque, self._velocity

    def add(self, torque_nm: np.ndarray, velocity_rad_s: np.ndarray, step_s: float) -> None:
        """Physics steps of ``step_s`` seconds each, row k holding step k's τ and ω of every servo."""
        power = torque_nm * velocity_rad_s
        self._positive_work_j += float(np.maximum(power, 0.0).sum()) * step_s
        self._torque_impulse_nms += float(np.abs(torque_nm).sum()) * step_s
        self._seconds += len(torque_nm) * step_s

    def reading(self) -> ServoEnergy:
        m = self.model
        current_seconds = self.servos * m.idle_current_a * self._seconds  # A·s, every servo idling
        current_seconds += self._torque_impulse_nms / m.torque_constant_nm_per_a
        return ServoEnergy(self._positive_work_j, m.supply_voltage_v * current_seconds)


def cost_of_transport(energy_j: float | None, mass_kg: float, distance_m: float | None) -> float | None:
    """E / (m·g·d); None without an energy, or when the run moved less than ``MIN_TRANSPORT_DISTANCE_M``
    towards the goal (a robot that stands still or backs off transports nothing: not infinity)."""
    if energy_j is None or distance_m is None or distance_m < MIN_TRANSPORT_DISTANCE_M:
        return None
    return energy_j / (mass_kg * STANDARD_GRAVITY_M_S2 * distance_m)
