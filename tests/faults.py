"""Faults injected into a real engine's physics state, shared by the episode and optimizer tests."""

from __future__ import annotations

import numpy as np
import pybullet


def flip_mujoco(backend):
    backend.data.qpos[3:7] = [0.0, 1.0, 0.0, 0.0]


def blow_up_mujoco(backend):
    backend.data.qvel[0] = np.nan


def flip_pybullet(backend):
    pos, _ = pybullet.getBasePositionAndOrientation(backend.robot, physicsClientId=backend.client)
    pybullet.resetBasePositionAndOrientation(
        backend.robot, pos, [1.0, 0.0, 0.0, 0.0], physicsClientId=backend.client
    )


def blow_up_pybullet(backend):
    pybullet.resetBaseVelocity(backend.robot, [np.nan, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=backend.client)


FAULTS = {
    "flip": {"mujoco": flip_mujoco, "pybullet": flip_pybullet},
    "blow_up": {"mujoco": blow_up_mujoco, "pybullet": blow_up_pybullet},
}


def with_fault(backend, fault, after_s: float = 1.0):
    """Fault injection at the physics state, once ``after_s`` seconds into the run (around the
    public ``advance`` the episode calls every control period)."""
    advance, elapsed = backend.advance, [0.0]

    def faulty(duration):
        elapsed[0] += duration
        if elapsed[0] > after_s:
            fault(backend)
        return advance(duration)

    backend.advance = faulty
    return backend


def blow_up_first_runs(backend, runs: int, after_s: float = 1.0):
    """The physics of the first ``runs`` episodes blows up ``after_s`` into each; later ones run clean.

    Counts episodes by ``reset`` (the public call that starts each one)."""
    reset, started = backend.reset, [0]

    def counting_reset(seed):
        started[0] += 1
        return reset(seed)

    backend.reset = counting_reset
    advance, elapsed = backend.advance, [0.0, -1]

    def faulty(duration):
        if elapsed[1] != started[0]:
            elapsed[:] = [0.0, started[0]]
        elapsed[0] += duration
        if started[0] <= runs and elapsed[0] > after_s:
            FAULTS["blow_up"][type(backend).__name__.removesuffix("Backend").lower()](backend)
        return advance(duration)

    backend.advance = faulty
    return backend
