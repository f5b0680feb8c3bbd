"""The real Alli-bot (``backend=robot``): the gait runs on board, the host closes the loop by camera.

Per run: the operator places the robot (prompted when ``interactive``), the gait and its
steering gains go over the serial link (SET_GAIT, START), then at every control tick the
host sends the error angle computed from the newest camera frame. Runs are timed by
camera timestamps. Faults end the run with a reason, never silently: a link that
stays down, a camera that stalls, a marker lost for longer than ``marker_lost_s`` (a
shorter loss holds the last seen position; it is never extrapolated), the robot's own
watchdog. Ctrl-C sends ESTOP first.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Mapping

import numpy as np

from allibot.backends.base import Backend
from allibot.backends.config import RobotBackendConfig
from allibot.core.clock import SharedClock, WallClock
from allibot.core.interfaces import ControlCommand, Observation, OnboardSteering
from allibot.hardware.link import LinkError, RobotInUse, SerialLink
from allibot.hardware.protocol import STEERING_FIELDS, VERSION, Gait, Message, State, Type, set_gait
from allibot.physics.energy import ServoEnergy
from allibot.robot.geometry import RobotGeometry
from allibot.vision.camera import Camera, CameraError
from allibot.vision.floor_map import FloorMap
from allibot.vision.markers import MarkerDetector

log = logging.getLogger(__name__)
GAITS = {"trot": Gait.TROT, "anguilliform": Gait.ANGUILLIFORM}
# Shows the operator a question and returns the answer typed (``input`` at a terminal).
OperatorPrompt = Callable[[str], str]
PLACE_THE_ROBOT = "place the robot at the start, then press Enter (s = skip this run, a = abort): "
# What a robot run records instead of energy numbers (docs/hardware.md, "Energy").
ENERGY_NOT_REPORTED = (
    "the robot reports no supply current or joint torque: STATUS carries its state, gait time, "
    "watchdog trips and joint targets only"
)


class OperatorAbort(KeyboardInterrupt):
    """The operator chose to abort at the prompt: handled like Ctrl-C (saved, resumable)."""


class RobotBackend(Backend):
    """The physical Alli-bot (``backend=robot``): serial link out, overhead camera in (docs/hardware.md).

    **Arguments** ``RobotBackend(config, geometry, control_period_s, prompt)``, built by
    ``backend_from_config`` from the composed config (no terrain or slope: the robot is on
    whatever floor it stands on):

    - ``config`` (``RobotBackendConfig``, ``backend.<key>=`` on the command line): ``port``
      the serial (ZigBee) device, a pty or ``socket://host:port``; ``baudrate``; ``camera``
      device index, video file or stream URL; ``floor_map`` the floor homography file from
      ``python -m allibot.floormap`` (``calibration``, its old name, is read for one
      release); ``interactive`` prompt the operator before each run; ``max_frame_age_s``
      s: a newest frame older than this means the camera stalled; ``marker_lost_s`` s a
      marker may stay unseen, its last position held, before the run fails;
      ``status_timeout_s`` s without a STATUS frame: the link is down; ``clock`` the
      emulator's clock file (it prints ``clock: <file>``): every time and timeout is then
      read in simulated time, in lock-step with the emulator (empty: the wall clock).
    - ``geometry``: the ``RobotGeometry`` of ``conf/robot`` (the host's joint limits).
    - ``control_period_s``: s between two commands (1 / ``task.control_hz``).
    - ``prompt``: asks the operator, when ``interactive``, to place the robot before each run;
      an answer starting with ``s`` skips the run, with ``a`` aborts (``OperatorAbort``). The
      backend itself reads and writes no terminal: a warning goes to its logger.

    Construction raises ``LinkError`` (one line) when the port cannot be opened, another
    program holds its lock (``PortInUse``), another host holds the robot (``RobotInUse``,
    docs/hardware.md section 9) or the robot speaks another protocol version.

    **Action** ``apply(ControlCommand)``: the robot runs the gait on board (``begin`` sends it
    with the steering gains), so only ``error_rad`` goes out, as ERROR_ANGLE, each tick; the
    returned joint targets are the command's after the base class's limits, which the
    firmware enforces again. ``advance`` paces the loop in real time on the camera's clock.

    **Observation**: ``time`` s since the run began, by camera timestamps; ``red_xy`` /
    ``green_xy`` on the floor, m, through the floor map (a marker missed for up to
    ``marker_lost_s`` holds its last position, never extrapolated); no tilt, joints or
    height; ``fault`` set when the link is silent, the camera stalls, a marker stays lost,
    the robot's watchdog fires, or the operator skips the run.

    **Start** ``reset(seed)``: the operator places the robot (prompted when ``interactive``);
    the first frame showing both markers. ``seed`` is unused: the start is where it stands.

    **Episode end** (``allibot/env/episode.py``, docs/episode.md; the backend never ends a run):
    ``reached`` (marker centroid within ``task.acceptance_radius_m`` of the goal),
    ``timeout`` (``task.timeout_s`` on the camera's clock), ``left_arena`` (beyond
    ``task.arena_half_width_m``), ``failed`` (a ``fault``); never ``flipped``, as no tilt is
    observed. ``end`` sends STOP; Ctrl-C sends ESTOP (``emergency_stop``) first.

    **Energy**: not measured (``servo_energy`` says why): the firmware has no current sensor to
    read and sends no measured joint state, and the host does not invent numbers.

    **Overrides**: ``_reset``, ``_advance`` (required), ``_on_command``, ``begin``, ``end``,
    ``emergency_stop``, ``servo_energy`` and ``close`` (the serial link and the camera).
    """

    config: RobotBackendConfig

    def __init__(
        self,
        config: RobotBackendConfig,
        geometry: RobotGeometry,
        control_period_s: float,
        prompt: OperatorPrompt = input,
    ) -> None:
        super().__init__(config, geometry, control_period_s)
        self.prompt = prompt
        self.floor_map = FloorMap.load(config.floor_map)
        # The emulator's simulated time when it names its clock file, else the wall clock.
        self.clock = SharedClock(config.clock) if config.clock else WallClock()
        try:  # a robot or camera refused lets the emulator's clock go at once, not when this process ends
            self.link = SerialLink(config.port, config.baudrate, clock=self.clock)
            self._check_protocol()
            try:
                self.camera = Camera(config.camera, clock=self.clock)
            except BaseException:
                self.link.close()
                raise
        except BaseException:
            self.clock.detach()
            raise
        self.detector = MarkerDetector()
        self._run_start = 0.0
        self._tick_start = 0.0
        self._started_at = 0.0
        self._last_seen: tuple[np.ndarray, np.ndarray, float] | None = None
        self._running = False

    def _check_protocol(self) -> None:
        """HELLO (``SerialLink.hello``); a robot that another host holds (``RobotInUse``), or
        of another protocol version, is refused in one line (its frames, even unanswered
        ones, name its version), the link closed."""
        try:
            version = self.link.hello().values[0]
        except LinkError as exc:
            if isinstance(exc, RobotInUse) or self.link.peer_version is None:
                self.link.close()
                raise
            version = self.link.peer_version
        if version != VERSION:
            self.link.close()
            raise LinkError(
                f"backend.port: the robot on {self.config.port} speaks protocol {version}, this host "
                f"{VERSION}: flash the firmware of this release (README, On the real robot)"
            )

    # Between runs -------------------------------------------------------------------------
    def _reset(self, rng: np.random.Generator) -> Observation:
        if self.config.interactive:
            answer = self.prompt(PLACE_THE_ROBOT).strip().lower()
            if answer.startswith("a"):
                raise OperatorAbort
            if answer.startswith("s"):
                return Observation(0.0, None, None, fault="run skipped by the operator")
        self._run_start = self.clock.now()  # observation times count from here until the run begins
        self._last_seen = None
        # Only a frame taken after this moment shows where the robot now stands: one from the
        # end of the last run would start this run at the goal.
        self.camera.wait_newer(self._run_start, timeout_s=self.config.max_frame_age_s)
        deadline = self._run_start + 5.0
        while True:  # wait for a frame that shows both markers
            obs = self._observe_frame(self.clock.now())
            if obs.fault is None and obs.red_xy is not None or self.clock.now() > deadline:
                break
            self.clock.sleep(0.05)
        if obs.fault is None and obs.red_xy is None:
            obs = Observation(0.0, None, None, fault="markers not visible at the start")
        return obs

    def begin(self, gait_name: str, params: Mapping[str, float], steering: OnboardSteering) -> None:
        values = {
            **params,
            **{name: getattr(steering, name) for name in STEERING_FIELDS},
        }
        for message in (
            set_gait(self.link.next_seq(), GAITS[gait_name], values),
            Message(Type.START, self.link.next_seq()),
        ):
            reply = self.link.request(message)
            if reply.type is Type.NACK:
                raise LinkError(f"the robot refused {message.type.name} (reason {reply.values[2]})")
        _, stamp = self.camera.latest(self.config.max_frame_age_s)
        self._run_start = self._tick_start = stamp
        self._started_at = self.clock.now()  # a STATUS read by then may be the last run's
        self._running = True

    def end(self) -> None:
        if self._running:
            self._running = False
            try:
                self.link.request(Message(Type.STOP, self.link.next_seq()))
            except LinkError as exc:
                log.warning("could not stop the robot: %s", exc)

    def emergency_stop(self) -> None:
        for _ in range(3):  # fire and forget, a few times: no waiting for acks now
            try:
                self.link.send(Message(Type.ESTOP, self.link.next_seq()))
            except LinkError:
                break
        self._running = False

    def servo_energy(self) -> ServoEnergy:
        return ServoEnergy.not_measured(ENERGY_NOT_REPORTED)

    # During a run ---------------------------------------------------------------------------
    def _on_command(self, command: ControlCommand) -> None:
        stamp_ms = round(self.clock.now() * 1000.0) & 0xFFFFFFFF
        with contextlib.suppress(LinkError):  # a dead link is reported by the next observation
            self.link.send(Message(Type.ERROR_ANGLE, self.link.next_seq(), (float(command.error_rad), stamp_ms)))

    def _advance(self, duration: float, setpoint_rad: np.ndarray) -> Observation:
        # The robot runs its own gait: pace the loop in real time, on the camera's clock.
        self.camera.wait_newer(self._tick_start + duration, timeout_s=duration + self.config.max_frame_age_s)
        obs = self._observe_frame(self._tick_start + duration)
        self._tick_start = max(self._tick_start + duration, self.clock.now() - duration)
        return obs

    def _observe_frame(self, now: float) -> Observation:
        # The camera first: while the host waits for a frame that never comes it sends the
        # robot nothing, so a stalled camera soon trips the watchdog too; the stall is the cause.
        try:
            frame, stamp = self.camera.latest(self.config.max_frame_age_s)
        except CameraError as exc:
            return Observation(now - self._run_start, None, None, fault=str(exc))
        status = self.link.status
        tripped = status is not None and status.values[0] == int(State.WATCHDOG)
        if self._running and tripped and self.link.status_time > self._started_at:
            return Observation(now - self._run_start, None, None, fault="the robot's watchdog stopped its servos")
        if self._running and self.clock.now() - self.link.status_time > self.config.status_timeout_s:
            return Observation(
                now - self._run_start, None, None, fault="serial link silent: no status from the robot"
            )
        red_px, green_px = self.detector.detect(frame)
        t = stamp - self._run_start
        if red_px is not None and green_px is not None:
            red, green = self.floor_map.to_floor(red_px), self.floor_map.to_floor(green_px)
            self._last_seen = (red, green, stamp)
            return Observation(t, red, green)
        if self._last_seen is not None and stamp - self._last_seen[2] <= self.config.marker_lost_s:
            return Observation(t, self._last_seen[0], self._last_seen[1])  # held, not extrapolated
        lost = "red" if red_px is None else "green"
        return Observation(
            t, None, None, fault=f"{lost} marker lost for more than {self.config.marker_lost_s:g} s"
        )

    def close(self) -> None:
        self.end()
        self.camera.close()
        self.link.close()
        self.clock.detach()
