"""Each physics step's servo torque and velocity from MuJoCo's sensor history, after one ``mj_step(nstep=n)``.

The energy meter needs τ and ω of every physics step (``allibot/physics/energy.py``). Read
after each of ten single ``mj_step`` calls, they cost ten calls a control period, and two
episodes on two threads then take turns at the GIL after every step instead of once a
period. Since 4.1 MuJoCo keeps a sensor's last ``nsample`` readings itself: with an
``actuatorfrc`` and an ``actuatorvel`` sensor per servo, ``nsample`` a period's steps, one
``mj_step(nstep=n)`` leaves the period's readings in ``mjData.history``, the values the
per-step reads gave (each step's reading is of the state that step started from, as
``actuator_force`` is after it).

MuJoCo has no call that reads a sensor's whole history (``mj_readSensor`` gives one sample
at a time), so this module reads the buffer's layout, the one private use of it: at
``sensor_historyadr`` a sensor's block is ``[.., cursor, times × nsample, values × nsample]``
(scalar sensors), ``cursor`` the newest reading's slot, the oldest at ``(cursor + 1) %
nsample`` (MuJoCo 4.1's engine and mujoco_warp's ``history.py``).
``tests/test_mujoco_history.py`` checks it against the per-step reads on the installed version.
"""

from __future__ import annotations

import mujoco
import numpy as np

CURSOR = 1  # the newest reading's slot, within a sensor's block
VALUES = 2  # + nsample: where the readings start, after the cursor and the times


class ServoHistory:
    """The 12 servos' torque (N·m) and joint velocity (rad/s) of the last physics steps.

    ``add_sensors`` puts the sensors on the spec before it is compiled; ``bind`` finds them
    in the compiled model; ``last(n)`` after ``n`` ≤ ``samples`` steps returns two (n, 12)
    arrays, row k for step k of them, in the servos' order.
    """

    def __init__(self, actuators: list[str], samples: int) -> None:
        self.actuators = actuators
        self.samples = samples
        self._history = np.zeros(0)
        self._torque_blocks = self._velocity_blocks = np.zeros(0, int)
        self._indices: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def add_sensors(self, spec: mujoco.MjSpec) -> None:
        for kind, prefix in (
            (mujoco.mjtSensor.mjSENS_ACTUATORFRC, "torque"),
            (mujoco.mjtSensor.mjSENS_ACTUATORVEL, "velocity"),
        ):
            for name in self.actuators:
                sensor = spec.add_sensor(
                    name=f"{prefix}_{name}", type=kind, objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=name
                )
                sensor.nsample = self.samples

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        def blocks(prefix: str) -> np.ndarray:
            return np.array([model.sensor_historyadr[model.sensor(f"{prefix}_{n}").id] for n in self.actuators])

        self._history = data.history  # a view: mj_resetData keeps the buffer in place
        self._torque_blocks, self._velocity_blocks = blocks("torque"), blocks("velocity")
        self._indices.clear()

    def last(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        cursor = int(self._history[self._torque_blocks[0] + CURSOR])
        key = (cursor, steps)
        if key not in self._indices:
            # Slots of the last ``steps`` readings, oldest first, for every sensor: (steps, 12) indices.
            slots = (cursor - steps + 1 + np.arange(steps)) % self.samples + VALUES + self.samples
            self._indices[key] = (self._torque_blocks + slots[:, None], self._velocity_blocks + slots[:, None])
        torque, velocity = self._indices[key]
        return self._history[torque], self._history[velocity]
