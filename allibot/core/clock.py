"""The host's clock: the wall clock on the real robot, the emulator's simulated time in emulation.

With ``backend.clock=<file>`` (the file ``python -m allibot.emulator`` prints as
``clock:``) every timestamp and timeout of the serial link, the camera and the robot
backend is read on the simulated clock, in lock-step with the emulator: the emulator
stands still except while the host waits, and then runs only as far as the wait allows.
Each wait therefore ends at the same simulated time, with the same bytes and camera
frames in the host's hands, however busy the machine or fast the emulator: an emulated
run takes longer on a busy machine, never turns out differently.

The file holds int64 slots (``Slot``, ``Slots``), each written by one side. The host
attaches by writing its process id; at every wait it *reports*: how far the emulator may
run (it ticks while its time is at most that, so it stops at the first tick past it),
how many of the robot's bytes the host had in hand when it last looked, and a new report
number. The emulator also stops after a reply it sends (an ACK, NACK or VERSION) that
the host had not seen at its report: the reply is what the host waits for, so it must
find the time as it was when the reply went out. When it stops, the emulator writes how
many bytes it has sent and the time of its newest camera frame, then the number of the
report it stopped for; the host then waits until it holds those bytes and that frame
(it is *settled*; the frame once its camera has had one) before it looks again. Before
each tick the emulator reads every byte the host has written, so a command lands at the
same tick however late the pty hands it over. A host whose process is gone, or that
detached (``close``), holds nothing.
"""

from __future__ import annotations

import mmap
import os
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

from allibot.core.errors import ConfigError

NOT_ATTACHED = -1  # the host's limit before it reported, and the frame slot before a frame
POLL_S = 0.0005  # wall seconds between two looks at the other side
# Wall s a settled state may take to arrive once the emulator stopped: longer means bytes
# were lost (another reader of the port took them, the port was reopened), which are then
# given up on rather than waited for.
SETTLE_S = 1.0


class Slot(IntEnum):
    """The clock file's int64 slots, each written by one side (µs are simulated time)."""

    SIM_US = 0  # emulator: its simulated time
    HOST_PID = 1  # host: its process id (0: no host)
    LIMIT_US = 2  # host: the emulator runs while its time is at most this
    HOST_RX = 3  # host: robot bytes in the host's hands at the report
    REPORT = 4  # host: the report's number (written last)
    HOST_WROTE = 5  # host: bytes written to the robot since it attached (counted before each write)
    ROBOT_SENT = 6  # emulator: bytes sent to this host since it attached
    FRAME_US = 7  # emulator: its newest camera frame's time
    HELD = 8  # emulator: the report it stopped for (written last)


FILE_SIZE = 8 * len(Slot)


class Slots:
    """The clock file's slots, mapped. Each read and write of a slot is one aligned 8-byte
    load or store (a native int64 memoryview), so a reader sees the old value or the new
    one, never a mix, however long the writer is preempted mid-write. ``struct.pack_into``
    is no such store: it zeroes the field, then writes it byte by byte."""

    def __init__(self, path: str | Path) -> None:
        with open(path, "r+b") as f:
            self._values = memoryview(mmap.mmap(f.fileno(), FILE_SIZE)).cast("q")

    def __getitem__(self, slot: Slot) -> int:
        return self._values[slot]

    def __setitem__(self, slot: Slot, value: int) -> None:
        self._values[slot] = value


class WallClock:
    """``time.monotonic``: the real robot's clock. The ``wrote`` / ``received`` /
    ``frame_arrived`` hooks, which the link and the camera call, only matter in lock-step."""

    lock_step = False  # whether time moves only while the host waits (``every_wait``)

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        self.wait_until(lambda: False, seconds)

    def wait_until(self, condition: Callable[[], bool], timeout_s: float, at: float | None = None) -> bool:
        """Poll ``condition`` until it holds (True) or ``timeout_s`` passed on this clock
        (False). ``at``: how far the emulator may run meanwhile (default: the wait's end;
        a camera waiting for a frame newer than ``at`` says so)."""
        start = time.monotonic()
        while not condition():
            if time.monotonic() - start >= timeout_s:
                return False
            time.sleep(POLL_S)
        return True

    def moving_on_its_own(self) -> bool:
        """Whether time passes while the host does nothing on this clock: the wall's always does."""
        return True

    def session(self) -> int:
        """A session id for the host on this clock (protocol.md, *Sessions*): random."""
        return secrets.randbits(32)

    def stamp(self, named: float | None) -> float:
        """The timestamp of a camera frame that has just arrived, its stream naming the time
        ``named`` (or None): on the wall clock, when it arrived."""
        return self.now()

    def wrote(self, nbytes: int) -> None:
        """The link is about to write ``nbytes`` to the robot."""

    def received(self, nbytes: int) -> None:
        """The link has read and dispatched ``nbytes`` more from the robot."""

    def frame_arrived(self, stamp: float) -> None:
        """The camera has a frame of time ``stamp``."""

    def detach(self) -> None:
        """The host is done with the robot."""


class SharedClock(WallClock):
    """The emulator's simulated time, read from its clock file, in lock-step with it. An
    emulator that does not stop for a report within ``frozen_after_s`` wall seconds is
    gone: the wait ends as a timeout, and the run fails with its reason, not hangs. While
    another live host holds the emulator, this one only reads its time (``lock_step`` is
    False): the robot refuses it, and the first host keeps the lock-step.

    ``sleep`` and ``wait_until`` are for one thread (the backend's); the hooks are
    thread-safe."""

    def __init__(self, path: str | Path, frozen_after_s: float = 30.0) -> None:
        self.frozen_after_s = frozen_after_s
        try:
            self._slots = Slots(path)
        except (OSError, ValueError) as exc:
            raise ConfigError(
                f"backend.clock: cannot map '{path}' ({exc}); allowed: the clock file the emulator printed"
            ) from None
        self._lock = threading.Lock()  # the link's two threads both count the bytes they write
        self._wrote = self._rx = 0
        self._rx_lost = 0  # robot bytes given up on: sent, never to arrive
        self._frame_us = NOT_ATTACHED
        self._frame_given_up_us = NOT_ATTACHED
        self._every_wait: list[Callable[[], None]] = []
        self._waiting, self._left_wait_at = False, -1.0
        self._report = self._slots[Slot.REPORT]  # go on from an earlier host's count: any change is news
        holder = self._slots[Slot.HOST_PID]
        # Another live host holds this emulator: this one only reads its time (the robot will
        # refuse it anyway), so as not to take the lock-step from under the first.
        self.lock_step = self._attached = holder in (0, os.getpid()) or not alive(holder)
        self._session = super().session()
        if self._attached:
            self._attach(frozen_after_s)
            self._session = self._attach_report & 0xFFFFFFFF

    def _attach(self, frozen_after_s: float) -> None:
        for slot, value in ((Slot.HOST_WROTE, 0), (Slot.HOST_RX, 0), (Slot.LIMIT_US, NOT_ATTACHED)):
            self._slots[slot] = value
        self._tell(NOT_ATTACHED, 0)
        self._attach_report = self._report
        self._slots[Slot.HOST_PID] = os.getpid()  # the emulator stops where it is
        asked_at = time.monotonic()
        while self._slots[Slot.HELD] != self._report and time.monotonic() - asked_at < frozen_after_s:
            time.sleep(POLL_S)
        # The frames drawn before this host came are not waited for: the stream's first is newer.
        self._frame_given_up_us = self._slots[Slot.FRAME_US]

    def now(self) -> float:
        return self._slots[Slot.SIM_US] / 1e6

    def every_wait(self, call: Callable[[], None]) -> None:
        """``call`` before every step of every wait: what the host would do on the side
        while time passes (the link's heartbeat), done at the same simulated times each run."""
        self._every_wait.append(call)

    def moving_on_its_own(self) -> bool:
        """In lock-step the time moves only in the host's waits, unless the emulator runs without
        it (another program talking to the robot): true when it moved since the last wait."""
        return not self._attached or not self._waiting and self.now() != self._left_wait_at

    def wait_until(self, condition: Callable[[], bool], timeout_s: float, at: float | None = None) -> bool:
        if not self._attached:
            return self._watch(condition, timeout_s)
        self._waiting = True
        try:
            return self._lock_step_wait(condition, timeout_s, at)
        finally:
            self._left_wait_at, self._waiting = self.now(), False

    def _lock_step_wait(self, condition: Callable[[], bool], timeout_s: float, at: float | None) -> bool:
        start = self.now()
        limit = start + timeout_s if at is None else at
        while True:
            in_hand = self._rx + self._rx_lost  # before the look: a reply landing after it is news
            if condition():
                return True
            now = self.now()
            if now - start >= timeout_s:
                return False
            for call in self._every_wait:
                call()
            # A limit already passed (a frame late, a stalled camera): one more tick.
            self._tell(round(max(limit, now) * 1e6), in_hand)
            if not self._settle():
                return False  # the emulator is gone: a timeout, as on the wall clock

    def _watch(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        """A wait of a host that does not hold the emulator: on its time, as it runs."""
        start, seen, moved_at = self.now(), self.now(), time.monotonic()
        while not condition():
            now = self.now()
            if now - start >= timeout_s:
                return False
            if now != seen:
                seen, moved_at = now, time.monotonic()
            elif time.monotonic() - moved_at > self.frozen_after_s:
                return False
            time.sleep(POLL_S)
        return True

    def _tell(self, limit_us: int, in_hand: int) -> None:
        """A report: the emulator may run to ``limit_us``; the host holds ``in_hand`` bytes."""
        self._report += 1
        self._slots[Slot.LIMIT_US] = limit_us
        self._slots[Slot.HOST_RX] = in_hand
        self._slots[Slot.REPORT] = self._report

    def _settle(self) -> bool:
        """Until the emulator stopped for the last report and what it sent and drew before
        stopping is here; False if it never stopped (gone). Bytes or a frame that do not
        arrive within ``SETTLE_S`` of the stop are given up on."""
        asked_at = time.monotonic()
        stopped_at = None
        while True:
            if self._slots[Slot.HELD] == self._report:
                sent, frame_us = self._slots[Slot.ROBOT_SENT], self._slots[Slot.FRAME_US]
                # No camera frame yet: no camera reads the stream, and the first one it
                # reads is the newest anyway.
                newest = max(self._frame_us, self._frame_given_up_us)
                frame_in = self._frame_us == NOT_ATTACHED or frame_us <= newest
                if self._rx + self._rx_lost >= sent and frame_in:
                    return True
                stopped_at = stopped_at or time.monotonic()
                if time.monotonic() - stopped_at > SETTLE_S:
                    with self._lock:
                        self._rx_lost = max(self._rx_lost, sent - self._rx)
                    self._frame_given_up_us = frame_us
                    return True
            elif time.monotonic() - asked_at > self.frozen_after_s:
                return False
            time.sleep(POLL_S)

    def session(self) -> int:
        """The number of this host's attach, which no other host on this emulator has: the
        same sequence of hosts on a fresh emulator then sends the same bytes."""
        return self._session

    def stamp(self, named: float | None) -> float:
        """On the emulator's clock, the simulated time the emulator drew the frame at."""
        return self.now() if named is None else named

    def wrote(self, nbytes: int) -> None:
        with self._lock:
            self._wrote += nbytes
            if self._attached:
                self._slots[Slot.HOST_WROTE] = self._wrote

    def received(self, nbytes: int) -> None:
        with self._lock:
            self._rx += nbytes

    def frame_arrived(self, stamp: float) -> None:
        self._frame_us = max(self._frame_us, round(stamp * 1e6))

    def detach(self) -> None:
        """The robot is let go: the emulator stops waiting for this host."""
        if self._attached:
            self._attached = False
            self._slots[Slot.HOST_PID] = 0


@dataclass(frozen=True)
class HostView:
    """What the emulator reads of its host at one look (``ClockFile.host``)."""

    pid: int
    report: int
    limit_us: int  # it may tick while its time is at most this
    rx: int  # robot bytes the host had in hand at the report
    wrote: int  # bytes the host has written since it attached


class ClockFile:
    """The emulator's end: publishes the simulated time, reads the host's reports, says
    where it stopped."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.write_bytes(b"\0" * FILE_SIZE)
        self._slots = Slots(path)
        for slot in (Slot.LIMIT_US, Slot.FRAME_US, Slot.HELD):
            self._slots[slot] = NOT_ATTACHED

    def publish(self, sim_us: int) -> None:
        self._slots[Slot.SIM_US] = sim_us

    def host(self) -> HostView | None:
        """The attached host's last report, or None when no live host is attached. The
        report number is read first: the limit and byte count read after it are as new."""
        pid = self._slots[Slot.HOST_PID]
        if pid == 0:
            return None
        report = self._slots[Slot.REPORT]
        return HostView(
            pid,
            report,
            self._slots[Slot.LIMIT_US],
            self._slots[Slot.HOST_RX],
            self._slots[Slot.HOST_WROTE],
        )

    def sent(self, nbytes: int) -> None:
        """How many bytes this host has been sent since it attached."""
        self._slots[Slot.ROBOT_SENT] = nbytes

    def frame(self, sim_us: int) -> None:
        self._slots[Slot.FRAME_US] = sim_us

    def hold(self, report: int) -> None:
        """Stopped for ``report``: written after the bytes sent and the frame."""
        self._slots[Slot.HELD] = report


def alive(pid: int) -> bool:
    """A process that exists and is not a zombie (a forked test host not yet reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except (OSError, IndexError):
        return False
