"""``allibot/backends/mujoco_history.py`` reads MuJoCo's sensor-history buffer by its layout, which
MuJoCo does not publish as an API: these tests hold that reading to the per-step reads of
``actuator_force`` and ``actuator_velocity`` on the installed MuJoCo (written against 4.1)."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from allibot.core.interfaces import ControlCommand
from allibot.robot.geometry import JOINT_NAMES
from tests.backend_factory import make_backend


def per_step_reads(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Each step's servo torque and velocity, read after the step: what the history must hold."""
    torque, velocity = np.zeros((steps, model.nu)), np.zeros((steps, model.nu))
    for k in range(steps):
        mujoco.mj_step(model, data)
        torque[k], velocity[k] = data.actuator_force, data.actuator_velocity
    return torque, velocity


@pytest.mark.parametrize("steps", [10, 3, 1])
def test_the_history_holds_every_steps_servo_torque_and_velocity_in_order(steps):
    backend, _ = make_backend("mujoco")
    backend.reset(7)
    rng = np.random.default_rng(0)
    model, data = backend.model, backend.data
    for _ in range(25):  # the ring's cursor goes all the way round, from wherever the settling left it
        data.ctrl[:] = rng.uniform(-0.4, 0.4, model.nu)
        twin = copy.copy(data)  # the same state, stepped one step at a time
        expected = per_step_reads(model, twin, steps)
        mujoco.mj_step(model, data, nstep=steps)
        torque, velocity = backend.servo_history.last(steps)
        assert torque.flags.c_contiguous and torque.shape == (steps, model.nu)
        np.testing.assert_array_equal(
            torque, expected[0], err_msg=f"MuJoCo {mujoco.__version__}: the history's layout changed"
        )
        np.testing.assert_array_equal(velocity, expected[1])
        assert np.abs(expected[0]).max() > 0 and np.abs(expected[1]).max() > 0, "a motion, not a robot at rest"
        np.testing.assert_array_equal(data.qpos, twin.qpos)  # the sensors change nothing of the physics


def test_a_period_longer_than_the_history_is_metered_in_stretches():
    """``advance`` over 2.5 of the history's length: every step is metered once, none twice."""
    backend, cfg = make_backend("mujoco")
    samples = backend.servo_history.samples
    assert samples == round(1 / cfg.task.control_hz / cfg.backend.timestep)
    model, timestep = backend.model, backend.model.opt.timestep
    backend.reset(3)
    twin = copy.copy(backend.data)
    sent = backend.apply(ControlCommand(joint_targets_deg=np.full(12, 2.0), error_rad=0.0))
    twin.ctrl[[model.actuator(name).id for name in JOINT_NAMES]] = np.radians(sent)
    backend.advance(2.5 * samples * timestep)
    torque, velocity = per_step_reads(model, twin, round(2.5 * samples))
    work = float(np.maximum(torque * velocity, 0).sum()) * timestep
    assert work > 0
    assert backend.servo_energy().mechanical_work_j == pytest.approx(work, rel=1e-12)
    np.testing.assert_array_equal(backend.data.qpos, twin.qpos)
