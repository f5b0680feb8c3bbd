"""The servos of the robot description (``robot.servo``): torque, speed, position loop, set-point
response and electrical ratings, in the units their names say.

``RobotGeometry.servo`` carries it to the backends and the energy model; the config schema
registers this class for ``robot.servo``, so a key is overridden as ``robot.servo.<field>=``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ServoConfig:
    """The Alli-bot's HK15328D servos (thesis 5)."""

    stall_torque_nm: float = 1.18  # HK15328D: 12 kg·cm at 6 V
    max_speed_deg_s: float = 300.0  # HK15328D no-load ≈ 0.20 s / 60° at 6 V
    kp_nm_per_rad: float = 6.0  # position loop stiffness of the servo model
    damping_ratio: float = 1.0
    # How the set-point reaches that loop (allibot/physics/servo.py); 0 keeps it ideal.
    lag_s: float = 0.0  # first-order lag of the tracked set-point, s
    deadband_deg: float = 0.0  # set-point changes smaller than this are ignored, deg
    # The electrical model (allibot/physics/energy.py): I = idle + |τ| / k_t drawn at the supply
    # voltage, k_t = stall_torque_nm / (stall_current_a − idle_current_a).
    supply_voltage_v: float = 6.0  # the two 6 V buck converters that power the servos (thesis 5.2)
    # Assumed: the HK15328D's sheet gives no stall current; standard-size 12 kg·cm servos draw 1.5-2.5 A
    # stalled at 6 V. 2 A gives k_t ≈ 0.59 N·m/A at the horn.
    stall_current_a: float = 2.0
    # Assumed: a digital servo's electronics, holding position with no load, draw about 10 mA.
    idle_current_a: float = 0.01
