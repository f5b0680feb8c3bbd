"""The simulated Alli-bot: a firmware (``firmware.py``) around the MuJoCo body, behind a pseudo-terminal.

The host's bytes reach the firmware through a real pty; the firmware's replies go back
the same way. Every control period the firmware and the body advance together by the
same simulated time (the firmware's joint set-points drive the body), published in the
clock file (``allibot.core.clock``). The simulated time starts when a host first comes:
one on that clock (``backend.clock``), or the first byte on the pty from one that is not.
With a host on the clock the emulator runs in lock-step with it (the clock module says
how), at most ``speed`` times the wall clock (0: as fast as the host goes); with none it
keeps the wall clock. Either way the camera draws 30 frames a simulated second, each at
the tick that passes its frame time and stamped with that tick's time. Faults cut or
corrupt the link, on the simulated clock; the ground truth records where every run
started and ended, when it truly reached the goal (or how close it came) and its true
speed.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from allibot.config.schema import AllibotConfig
from allibot.core.clock import POLL_S, SETTLE_S, ClockFile, HostView, alive
from allibot.core.interfaces import ControlCommand
from allibot.emulator.firmware import Firmware
from allibot.env.experiment import Experiment
from allibot.hardware.protocol import STEERING_FIELDS, VERSION, Decoder, Message, State, Type, gait_params
from allibot.robot.geometry import RobotGeometry

if TYPE_CHECKING:
    from allibot.emulator.camera import CameraServer

CONTROL_DT_US = 20_000  # simulated time is counted in whole µs: the same ticks give the same times
CONTROL_DT = CONTROL_DT_US / 1e6
FRAME_US = 1_000_000 // 30  # the camera's frame period, on the simulated clock
ALIVE_CHECK_S = 0.05  # wall s between two looks at whether the host's process is still there

FAULTS = ("occlude", "stall", "silence", "corrupt", "truncate", "drop")


class Faults:
    """Test faults by kind (``FAULTS``), each from and until a time on the simulated clock
    ``now``: at once, or ``after_start_s`` into the next run (a test's fault then falls at
    the same point of the run however busy the machine is)."""

    def __init__(self, now: Callable[[], float]) -> None:
        self.now = now
        # kind -> (from, until) on the simulated clock: one tuple, so a reader on another
        # thread never sees one end of a window with the other end of the last one
        self.windows: dict[str, tuple[float, float]] = {}
        self._armed: dict[str, tuple[float, float]] = {}  # kind -> (after_start_s, seconds)

    def set(self, kind: str, seconds: float, after_start_s: float | None = None) -> None:
        if after_start_s is None:
            now = self.now()
            self.windows[kind] = (now, now + seconds)
        else:
            self._armed[kind] = (after_start_s, seconds)

    def run_started(self) -> None:
        """START: the armed faults are set to their times in this run."""
        armed, self._armed = self._armed, {}  # swapped, not cleared: the HTTP thread may arm another
        start = self.now()
        for kind, (after, seconds) in armed.items():
            self.windows[kind] = (start + after, start + after + seconds)

    def active(self, kind: str) -> bool:
        start, end = self.windows.get(kind, (0.0, 0.0))
        return start <= self.now() < end


class EmulatedRobot:
    """The firmware ``make_firmware`` makes for the robot's geometry, around a simulated body
    built from ``config`` (composed and checked, a ``calibration=<file>`` applied: the
    emulated robot can be a calibrated model). ``speed``: the most simulated seconds per
    wall second in lock-step (0: no limit). ``camera`` is set by whoever serves it."""

    def __init__(
        self,
        config: AllibotConfig,
        make_firmware: Callable[[RobotGeometry], Firmware],
        goal_m: float,
        radius_m: float,
        clock_file: Path,
        speed: float = 1.0,
    ) -> None:
        self.experiment = Experiment.of(config)
        self.backend = self.experiment.backend
        self.geometry = self.experiment.geometry
        self.firmware = make_firmware(self.geometry)
        self.goal, self.radius = np.array([goal_m, 0.0]), radius_m
        self.speed = speed
        self.sim_us = 0  # the firmware's and the body's clock
        self.started = False  # the simulated time stands at 0 until a host comes
        self.clock = ClockFile(clock_file)
        self.camera: CameraServer | None = None
        self.frame_us = -1  # the newest frame's time
        self.faults = Faults(lambda: self.sim_time)
        self.lock = threading.Lock()
        self.truth: list[dict] = []
        self.estops = 0
        self._run: dict | None = None
        self._steering: dict[str, float] = {}
        self._last_state = State.IDLE
        self.obs = self.backend.reset(0)
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)  # a full pty (nobody reading) drops frames, as a radio would
        self.master, self.slave_fd, self.port = master, slave, os.ttyname(slave)
        self.host_frames = Decoder()  # what the host asks, read for the ground truth's bookkeeping
        self.robot_frames = Decoder()  # what the robot answers, read for the replies the host waits for
        self.received = self.sent = 0  # bytes over the pty, both ways, since the emulator began
        # The lock-step host: its pid, and the byte counts when it attached (it counts from 0).
        self._host_pid, self._gone_pid, self._alive_at = 0, 0, 0.0
        self._received_base = self._sent_base = 0
        self._reply_end = 0  # sent bytes up to the end of the newest reply, counted for the host
        self._bytes_due_since: float | None = None

    @property
    def sim_time(self) -> float:
        return self.sim_us / 1e6

    # Serial side ----------------------------------------------------------------------
    def send(self, data: bytes) -> None:
        if not data or self.faults.active("drop"):
            return  # the radio link is gone, both ways
        answers = any(  # the heartbeat's own thread does not wait for its ack
            m.answers() not in (None, Type.HEARTBEAT) for m in self.robot_frames.feed(data)
        )
        frame = bytearray(data)
        if self.faults.active("corrupt") and len(frame) > 3:
            frame[1] ^= 0x5A  # a flipped byte: the host's CRC rejects the frame
        if self.faults.active("truncate"):
            del frame[len(frame) // 2 :]  # cut off mid-frame: the host's decoder drops the rest
        with contextlib.suppress(OSError):  # includes BlockingIOError: the frame is lost
            self.sent += os.write(self.master, bytes(frame))
        self.clock.sent(self.sent - self._sent_base)
        if answers:
            self._reply_end = self.sent - self._sent_base

    def read_host(self) -> None:
        """Every byte the pty holds, to the firmware now (unless the link is out)."""
        while True:
            try:
                data = os.read(self.master, 512)
            except OSError:  # includes BlockingIOError: nothing more now
                return
            self.received += len(data)
            self.started = True
            if self.faults.active("silence") or self.faults.active("drop"):
                continue  # the radio link is out: nothing gets through
            for message in self.host_frames.feed(data):
                self.keep_books(message)
            self.send(self.firmware.receive(data))

    def keep_books(self, m: Message) -> None:
        """A run starts at START and ends at STOP / ESTOP, before the robot acknowledges. A
        frame of another protocol version, which the firmware refuses, is said on stderr."""
        if m.version != VERSION:
            if m.type is not Type.HELLO:  # HELLO is answered in any version
                print(
                    f"allibot.emulator: refused {m.type.name} of protocol {m.version}: the robot speaks {VERSION}",
                    file=sys.stderr,
                    flush=True,
                )
            return
        if m.type is Type.ERROR_ANGLE and self._run is not None and m.session not in self._run["sessions"]:
            self._run["sessions"].append(m.session)
        if m.type is Type.SET_GAIT:
            self._steering = {name: gait_params(m)[1][name] for name in STEERING_FIELDS}
        elif m.type is Type.START:
            self.faults.run_started()
            self._run = {
                "start_xy": self.centroid().tolist(),
                "start_t": self.backend_time(),
                "reached_t": None,
                "closest_m": self.distance_to_goal(),
                "closest_t": self.backend_time(),
                "steering": self._steering,  # what the host sent: every gain reaches the robot
                "sessions": [m.session],  # every session that sent this run's START or its error angles
            }
        elif m.type in (Type.STOP, Type.ESTOP):
            self.estops += m.type is Type.ESTOP
            self.end_run()

    def end_run(self) -> None:
        self.close_run()
        # The 'operator' puts it back at the start before the robot acknowledges, so every
        # frame the host sees after the ack shows the robot at the start.
        self.obs = self.backend.reset(len(self.truth))

    # Body -----------------------------------------------------------------------------
    def centroid(self) -> np.ndarray:
        return 0.5 * (self.obs.red_xy + self.obs.green_xy)

    def backend_time(self) -> float:
        return self.obs.time

    def distance_to_goal(self) -> float:
        return float(np.linalg.norm(self.centroid() - self.goal))

    def track_run(self) -> None:
        """The true centroid against the goal, every control tick of a run: when it first came
        within r, and its closest approach."""
        if self._run is None:
            return
        distance, now = self.distance_to_goal(), self.backend_time()
        if distance < self._run["closest_m"]:
            self._run["closest_m"], self._run["closest_t"] = distance, now
        if self._run["reached_t"] is None and distance <= self.radius:
            self._run["reached_t"] = now

    def close_run(self) -> None:
        """The run's ground truth. The host ends a run as reached on its camera's view, which
        may see the goal a few millimetres before the true centroid is within r: such a run's
        true speed is taken to its closest approach, ``missed_m`` outside r, so every run the
        host counted as reached has a true speed and says how far it truly was from r."""
        if self._run is not None:
            run, self._run = self._run, None
            run["end_t"], run["end_xy"] = self.backend_time(), self.centroid().tolist()
            run["final_distance_m"] = self.distance_to_goal()  # where it stood at STOP / ESTOP
            run["missed_m"] = max(0.0, run["closest_m"] - self.radius)
            arrived_t = run["closest_t"] if run["reached_t"] is None else run["reached_t"]
            distance = float(np.linalg.norm(self.goal - np.array(run["start_xy"])))
            # None for a run that never came closer to the goal than its start.
            run["speed_cm_s"] = (
                100 * distance / (arrived_t - run["start_t"]) if arrived_t > run["start_t"] else None
            )
            self.truth.append(run)

    # Lock-step ------------------------------------------------------------------------
    def lock_step_host(self) -> HostView | None:
        """The host on the clock, if one is attached and its process is alive. A new one
        starts its byte counts at 0 (and starts the simulated time, if it is the first)."""
        host = self.clock.host()
        if host is None:
            self._host_pid = 0  # detached: the same process attaching again is a new host
            return None
        if host.pid == self._gone_pid:
            return None
        if host.pid != self._host_pid or time.monotonic() - self._alive_at > ALIVE_CHECK_S:
            if not alive(host.pid):
                self._gone_pid = host.pid
                return None
            self._alive_at = time.monotonic()
        if host.pid != self._host_pid:
            self._host_pid, self.started = host.pid, True
            self._received_base, self._sent_base, self._reply_end = self.received, self.sent, 0
            self.clock.sent(0)
        return host

    def answer_others(self, host: HostView) -> None:
        """Bytes beyond what the host says it wrote came from another program on the pty (a
        second host asking for the robot): the firmware answers them now, as a real robot
        would, without moving the body or the lock-step time."""
        surplus = self.received - self._received_base - host.wrote
        if surplus > 0:
            self._received_base += surplus
            self.send(self.firmware.answer())

    def bytes_due(self, host: HostView) -> bool:
        """The host wrote bytes the pty has not handed over yet: the tick waits for them (for
        ``SETTLE_S`` at most; bytes that do not come are given up on)."""
        if self.received - self._received_base >= host.wrote:
            self._bytes_due_since = None
            return False
        now = time.monotonic()
        self._bytes_due_since = self._bytes_due_since or now
        if now - self._bytes_due_since > SETTLE_S:
            self._received_base = self.received - host.wrote
            return False
        return True

    def stops_for(self, host: HostView) -> bool:
        """Past the host's limit, or a reply out that the host had not seen at its report."""
        return self.sim_us > host.limit_us or self._reply_end > host.rx

    def stop(self, host: HostView) -> None:
        """The stop for this report (after the tick's frame, if it drew one)."""
        self.clock.hold(host.report)

    def draw(self) -> None:
        """A camera frame of now, unless there is one already or the camera is stalled."""
        if self.camera is None or self.frame_us >= self.sim_us or self.faults.active("stall"):
            return
        self.camera.draw(self.sim_us)
        self.frame_us = self.sim_us
        self.clock.frame(self.sim_us)

    def tick(self) -> None:
        self.send(self.firmware.tick(CONTROL_DT))
        # On the trip only: the AVR's state comes with its next STATUS, so it may still
        # say WATCHDOG just after the host's START of the next run.
        tripped = self.firmware.state is State.WATCHDOG and self._last_state is not State.WATCHDOG
        self._last_state = self.firmware.state
        if tripped and self._run is not None:
            self.end_run()  # back at the start for the next run
        self.backend.apply(ControlCommand(self.firmware.targets, 0.0))  # the body needs no error
        # Under the lock: the HTTP thread reads the truth, and the body must not be reset
        # while it steps (that crashed the emulator: a segfault in libmujoco).
        self.obs = self.backend.advance(CONTROL_DT)
        self.track_run()
        self.sim_us += CONTROL_DT_US
        self.clock.publish(self.sim_us)
        if self.sim_us % FRAME_US < CONTROL_DT_US:
            self.draw()

    def control_loop(self) -> None:
        """Forever: the host's bytes in, then a tick, a stop for the host, or a wait."""
        pace = time.monotonic()
        while True:
            with self.lock:
                self.read_host()
                host = self.lock_step_host()
                if host is not None:
                    self.answer_others(host)
                if host is not None and self.bytes_due(host):
                    step = "wait"
                elif host is not None and self.stops_for(host):
                    self.stop(host)
                    step = "wait"
                elif not self.started:
                    self.draw()  # the stream's first frame, at 0
                    step = "wait"
                else:
                    self.tick()
                    step = "tick"
            if step == "wait":
                time.sleep(POLL_S)
                pace = time.monotonic()  # no catching up on the wall clock after a wait
                continue
            speed = self.speed if host is not None else 1.0  # with no host on the clock: the wall's pace
            if speed > 0:
                pace += CONTROL_DT / speed
                # Behind the wall clock (a busy machine): go on at once, both clocks stay together.
                time.sleep(max(0.0, pace - time.monotonic()))
                pace = max(pace, time.monotonic() - CONTROL_DT)
