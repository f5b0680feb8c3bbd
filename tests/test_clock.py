"""allibot.core.clock: the emulator's clock file read by the host, the host's progress read by the emulator."""

from __future__ import annotations

import threading
import time

from allibot.core import clock
from allibot.core.clock import ClockFile, SharedClock


def test_the_host_reads_the_simulated_time_and_the_emulator_reads_how_far_the_host_got(tmp_path):
    emulator = ClockFile(tmp_path / "clock")
    host = SharedClock(tmp_path / "clock")
    assert emulator.host_time() is None  # no host on this clock yet: the emulator keeps the wall clock
    emulator.publish(12.34)
    assert host.now() == 12.34
    host.caught_up(12.5)
    host.caught_up(12.4)  # another thread, less far: the furthest stands
    assert emulator.host_time() == 12.5


def test_a_wait_on_a_clock_that_stands_still_gives_up_instead_of_hanging(tmp_path):
    ClockFile(tmp_path / "clock").publish(3.0)  # an emulator that died at 3 s
    host = SharedClock(tmp_path / "clock", frozen_after_s=0.3)
    started = time.monotonic()
    assert host.wait_until(lambda: False, timeout_s=1.0) is False
    assert time.monotonic() - started >= 0.3


def test_every_wait_beats_whether_or_not_the_host_got_further_and_a_new_host_beats_on(tmp_path):
    emulator = ClockFile(tmp_path / "clock")
    host = SharedClock(tmp_path / "clock")
    assert emulator.host_beats() == 0
    host.caught_up(5.0)
    host.caught_up(1.0)  # no further: a slow host working through a lead it said it could take
    assert emulator.host_time() == 5.0 and emulator.host_beats() == 2
    emulator.publish(1.0)
    assert host.wait_until(lambda: True, timeout_s=0.5)  # a wait says how far, and beats
    assert emulator.host_time() == 5.0 and emulator.host_beats() == 3
    SharedClock(tmp_path / "clock").caught_up(0.1)  # the next host on this emulator
    assert emulator.host_beats() == 4


def test_threads_that_wait_at_once_never_move_the_host_time_or_the_beat_back(tmp_path, monkeypatch):
    """The host's link and camera threads share one clock. What the emulator reads of the host's time
    and heartbeat only ever grows, whichever thread writes: each write to the file is made slow here,
    so that unguarded threads would land an older value after a newer one."""
    ClockFile(tmp_path / "clock")  # the emulator's end makes the file
    host = SharedClock(tmp_path / "clock")
    pack_into, landed = clock.struct.pack_into, {clock.HOST_SLOT: [], clock.BEAT_SLOT: []}

    def slow_pack_into(fmt, buffer, offset, value):
        time.sleep(0.001)
        pack_into(fmt, buffer, offset, value)
        landed[offset].append(value)

    monkeypatch.setattr(clock.struct, "pack_into", slow_pack_into)
    threads, calls = 4, 25

    def report(k: int) -> None:
        for n in range(calls):
            host.caught_up((n * threads + k) / 1e3)

    workers = [threading.Thread(target=report, args=(k,)) for k in range(threads)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    monkeypatch.undo()
    beats, host_us = landed[clock.BEAT_SLOT], landed[clock.HOST_SLOT]
    assert beats == sorted(beats) and beats[-1] == threads * calls
    assert host_us == sorted(host_us) and host_us[-1] == (calls * threads - 1) * 1000
