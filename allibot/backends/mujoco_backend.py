"""MuJoCo implementation of the backend interface."""

from __future__ import annotations

import logging
import math

import mujoco
import numpy as np

from allibot.backends.base import SETTLE_S, SimulatorBackend
from allibot.backends.config import MujocoBackendConfig, TerrainConfig
from allibot.backends.mujoco_history import ServoHistory
from allibot.backends.mujoco_model import build_spec
from allibot.core.interfaces import Observation
from allibot.robot.geometry import JOINT_NAMES

logger = logging.getLogger(__name__)
# MuJoCo's own warnings (an unstable step) go to the run's log, not to MUJOCO_LOG.TXT in the
# working folder; the episode reports the failed run itself.
mujoco.set_mju_user_warning(lambda message: logger.info("MuJoCo: %s", message))

BADQPOS, BADQVEL, BADQACC = (
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
)


class MujocoBackend(SimulatorBackend[MujocoBackendConfig]):
    """The Alli-bot in MuJoCo (``backend=mujoco``), built through ``MjSpec`` from ``conf/robot``.

    **Arguments** ``MujocoBackend(config, geometry, terrain, slope_deg, control_period_s)``
    (``SimulatorBackend`` describes the last four). ``config`` is a ``MujocoBackendConfig``
    (``backend.<key>=``): ``timestep`` s per physics step of the implicit-fast integrator,
    ``solver_iterations``, ``start_jitter_m`` (m) and ``start_jitter_deg`` (deg).

    **Action**: the 12 servos are position actuators (``robot.servo.kp_nm_per_rad``, damped
    by ``damping_ratio``, force-limited to ``stall_torque_nm``, with a rotor inertia) with
    the joints' limits as their control range; ``apply`` returns the targets they are sent.

    **Observation**: as ``SimulatorBackend``'s, the markers being sites on the torsos;
    ``finite`` is also False once MuJoCo has reset a bad state itself (its BADQPOS, BADQVEL
    or BADQACC warning), which a run ends as ``failed``.

    **Episode end**: ``reached``, ``timeout``, ``flipped``, ``left_arena`` or ``failed``,
    decided by ``allibot/env/episode.py`` (see ``SimulatorBackend``, docs/episode.md).

    **Overrides**: ``_build``, ``_reset`` and ``_advance``, the required override points.
    """

    def _build(self, terrain: TerrainConfig) -> None:
        geometry = self.geometry
        self.spec = build_spec(
            geometry,
            terrain.friction,
            self.slope_deg,
            self.config.timestep,
            self.config.solver_iterations,
            ground=self.water is None,
        )
        # The energy meter's τ and ω of every step of a period, from MuJoCo's own sensor history;
        # the actuators in the model's order, which fixes the order the meter sums them in.
        steps_per_period = max(1, round(self.control_period_s / self.config.timestep))
        self.servo_history = ServoHistory([actuator.name for actuator in self.spec.actuators], steps_per_period)
        self.servo_history.add_sensors(self.spec)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.servo_history.bind(self.model, self.data)
        # The servos' actuators in JOINT_NAMES order: data.ctrl[actuator_ids] are their set-points, rad.
        self.actuator_ids = np.array([self.model.actuator(n).id for n in JOINT_NAMES])
        self._joint_qpos = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in JOINT_NAMES])
        self._red = self.model.site("red_marker").id
        self._green = self.model.site("green_marker").id
        self._root = self.model.body(geometry.links[0].name).id
        self._links = np.array([self.model.body(link.name).id for link in geometry.links])
        self._tree_root = int(self.model.body_rootid[self._root])
        self._centers = np.array([link.center for link in geometry.links])
        self._t0 = 0.0
        # Views of MjData's buffers, taken once: each attribute access builds a new array, and
        # the control loop reads these every tick (mj_resetData keeps the buffers in place).
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self._site_xpos, self._xmat, self._xpos = self.data.site_xpos, self.data.xmat, self.data.xpos
        self._warnings = self.data.warning.number  # how often each warning fired (a view too)

    def _reset(self, rng: np.random.Generator) -> Observation:
        mujoco.mj_resetData(self.model, self.data)
        root_xy, yaw = self.start_pose(rng)
        self.data.qpos[:3] = [root_xy[0], root_xy[1], self.start_height]
        self.data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        self.data.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._step(max(1, round(SETTLE_S / self.model.opt.timestep)))
        self._t0 = self.data.time
        return self._observe()

    def _advance(self, duration: float, setpoint_rad: np.ndarray) -> Observation:
        self._ctrl[self.actuator_ids] = setpoint_rad
        timestep = self.model.opt.timestep
        remaining = max(1, round(duration / timestep))
        while remaining:  # one stretch a period, unless a caller's period is longer than the history
            steps = min(remaining, self.servo_history.samples)
            self._step(steps)
            self.energy_meter.add(*self.servo_history.last(steps), timestep)
            remaining -= steps
        return self._observe()

    def _step(self, n: int) -> None:
        """``n`` physics steps: in one call on the ground (the GIL released for all of them), one at a
        time on water, whose forces depend on the state and are refreshed before every step."""
        if self.water is None:
            mujoco.mj_step(self.model, self.data, nstep=n)
            return
        for _ in range(n):
            self._apply_water()
            mujoco.mj_step(self.model, self.data)

    def _apply_water(self) -> None:
        d, links = self.data, self._links
        rotation = d.xmat[links].reshape(-1, 3, 3)
        center = d.xpos[links] + np.einsum("nij,nj->ni", rotation, self._centers)
        # cvel: [ω, v] of each body at its tree root's centre of mass, world orientation.
        spin = d.cvel[links, :3]
        velocity = d.cvel[links, 3:] + np.cross(spin, center - d.subtree_com[self._tree_root])
        water = self.water.forces(center, rotation, velocity, spin)
        com = d.xipos[links]  # xfrc_applied acts at each body's centre of mass
        d.xfrc_applied[links, :3] = water.force
        d.xfrc_applied[links, 3:] = water.torque + np.cross(water.point - com, water.force)

    def _diverged(self) -> bool:
        """MuJoCo resets a diverged state by itself (and warns): count that as a blow-up too."""
        warnings = self._warnings  # three reads, not a fancy index: every tick asks
        return bool(warnings[BADQPOS] or warnings[BADQVEL] or warnings[BADQACC])

    def _observe(self) -> Observation:
        finite = bool(np.isfinite(self._qpos).all() and np.isfinite(self._qvel).all() and not self._diverged())
        up_z = float(self._xmat[self._root, 8]) if finite else 1.0
        return Observation(
            time=self.data.time - self._t0,
            red_xy=self._site_xpos[self._red, :2].copy(),
            green_xy=self._site_xpos[self._green, :2].copy(),
            tilt_deg=math.degrees(math.acos(max(-1.0, min(1.0, up_z)))),
            joints_deg=np.degrees(self._qpos[self._joint_qpos]),
            height_m=float(self._xpos[self._root, 2]),
            finite=finite,
        )
