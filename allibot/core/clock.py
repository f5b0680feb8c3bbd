"""The host's clock: the wall clock on the real robot, the emulator's simulated time in emulation.

With ``backend.clock=<file>`` (the file ``python -m allibot.emulator`` prints as
``clock:``) every timestamp and timeout of the serial link, the camera and the robot
backend is read on the simulated clock, and the host tells the emulator how far it has
got: the emulator never runs more than a few frames ahead of the host (lock-step). A busy
machine then makes an emulated run take longer, never turn out differently.

The file holds three little-endian int64s: the simulated time in microseconds (written
by the emulator at every control tick), the time the host has caught up to, in
microseconds, and the host's heartbeat, a count (both written by the host whenever it
waits). The heartbeat tells a slow host from a gone one: a host that said it may be
waited for up to a time still ahead (an ack's timeout, say) says nothing new about its
progress for a while, but it beats at every wait. An int64 store is one aligned 8-byte
write, so a reader sees the old value or the new one; each is read until two reads agree
all the same.
"""

from __future__ import annotations

import mmap
import struct
import threading
import time
from collections.abc import Callable
from pathlib import Path

from allibot.core.errors import ConfigError

SIM_SLOT, HOST_SLOT, BEAT_SLOT = 0, 8, 16
FILE_SIZE = 24
NOT_ATTACHED = -1  # the host slot before a host on this clock waited for anything
POLL_S = 0.001  # wall seconds between two looks at a condition


class WallClock:
    """``time.monotonic``: the real robot's clock."""

    frozen_after_s = float("inf")  # wall s a clock may stand still before a wait gives up

    def now(self) -> float:
        return time.monotonic()

    def caught_up(self, t: float) -> None:
        """The host has done all it had to up to ``t`` (only the emulator's clock cares)."""

    def sleep(self, seconds: float) -> None:
        self.wait_until(lambda: False, seconds)

    def wait_until(self, condition: Callable[[], bool], timeout_s: float, at: float | None = None) -> bool:
        """Poll ``condition`` until it holds (True) or ``timeout_s`` passed on this clock
        (False). ``at``: how far the emulator may run meanwhile (default: the wait's end;
        a camera waiting for a newer frame says which, so the emulator stays close)."""
        start = self.now()
        self.caught_up(start + timeout_s if at is None else at)
        seen, moved_at = start, time.monotonic()
        while not condition():
            now = self.now()
            if now - start >= timeout_s:
                return False
            if now != seen:
                seen, moved_at = now, time.monotonic()
            elif time.monotonic() - moved_at > self.frozen_after_s:  # the emulator is gone
                return False
            time.sleep(POLL_S)
        return True


class SharedClock(WallClock):
    """The emulator's simulated time, read from its clock file. A clock that stands still
    for ``frozen_after_s`` wall seconds while the host waits has lost its emulator: the
    wait times out as on the wall clock, and the run fails with its reason, not hangs."""

    def __init__(self, path: str | Path, frozen_after_s: float = 30.0) -> None:
        self.frozen_after_s = frozen_after_s
        try:
            with open(path, "r+b") as f:
                self._map = mmap.mmap(f.fileno(), FILE_SIZE)
        except (OSError, ValueError) as exc:
            raise ConfigError(
                f"backend.clock: cannot map '{path}' ({exc}); allowed: the clock file the emulator printed"
            ) from None
        self._caught_up = NOT_ATTACHED
        self._beats = read_slot(self._map, BEAT_SLOT)  # go on from an earlier host's count: any change is news
        self._lock = threading.Lock()  # the link's and the camera's threads both wait on this clock

    def now(self) -> float:
        return read_slot(self._map, SIM_SLOT) / 1e6

    def caught_up(self, t: float) -> None:
        """Thread-safe: of several threads' reports the furthest is kept, and every one beats."""
        us = round(t * 1e6)
        with self._lock:
            if us > self._caught_up:  # the host's threads each report: keep the furthest
                self._caught_up = us
                struct.pack_into("<q", self._map, HOST_SLOT, us)
            self._beats += 1  # every wait, whether or not it got further: this host is alive
            struct.pack_into("<q", self._map, BEAT_SLOT, self._beats)


def read_slot(shared: mmap.mmap, slot: int) -> int:
    while True:
        first, second = struct.unpack_from("<q", shared, slot)[0], struct.unpack_from("<q", shared, slot)[0]
        if first == second:
            return first


class ClockFile:
    """The emulator's end: publishes the simulated time and reads how far the host has got."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.write_bytes(struct.pack("<qqq", 0, NOT_ATTACHED, 0))
        with open(path, "r+b") as f:
            self._map = mmap.mmap(f.fileno(), FILE_SIZE)

    def publish(self, t: float) -> None:
        struct.pack_into("<q", self._map, SIM_SLOT, round(t * 1e6))

    def host_time(self) -> float | None:
        """Where the host has caught up to, s; None while no host on this clock has waited."""
        us = read_slot(self._map, HOST_SLOT)
        return None if us == NOT_ATTACHED else us / 1e6

    def host_beats(self) -> int:
        """How many times the host has waited: a count that stands still means the host does."""
        return read_slot(self._map, BEAT_SLOT)
