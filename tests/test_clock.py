"""allibot.core.clock: lock-step between a host and an emulator through the clock file.

The emulator here is a few lines written from the protocol in the clock module's
docstring, not the real one: it ticks by 20 ms while its time is at most the host's
limit, stops after a reply the host had not seen, and says where it stopped.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable

from allibot.core import clock
from allibot.core.clock import ClockFile, SharedClock, Slot, alive

TICK_US = 20_000


class ToyEmulator:
    """Ticks in a thread once a host is attached; ``on_tick(sim_us)`` may return a number of
    bytes it sends, a reply."""

    def __init__(self, path, on_tick: Callable[[int], int] = lambda sim_us: 0) -> None:
        self.file, self.on_tick = ClockFile(path), on_tick
        self.sim_us, self.sent, self.reply_end, self.stop = 0, 0, 0, threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        while not self.stop.is_set():
            host = self.file.host()
            if host is None:  # no host yet: the time stands at 0
                time.sleep(0.0005)
            elif self.sim_us <= host.limit_us and self.reply_end <= host.rx:
                self.sim_us += TICK_US
                self.file.publish(self.sim_us)
                sent = self.on_tick(self.sim_us)
                if sent:
                    self.sent += sent
                    self.reply_end = self.sent
                    self.file.sent(self.sent)
            else:
                self.file.hold(host.report)
                time.sleep(0.0005)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()


def test_a_wait_ends_at_the_first_tick_past_its_limit_and_the_time_then_stands(tmp_path):
    emulator = ToyEmulator(tmp_path / "clock")
    try:
        host = SharedClock(tmp_path / "clock")
        attached_at = host.now()
        time.sleep(0.2)
        assert host.now() == attached_at  # attached: it stops where it is, and waits
        host.sleep(0.05)
        assert round(host.now() - attached_at, 6) == 0.06  # 0.05 s is not a tick: the next one
        host.sleep(0.04)
        assert round(host.now() - attached_at, 6) == 0.06 + 0.06  # 0.04 s ends on a tick: one past it
        time.sleep(0.2)
        assert round(host.now() - attached_at, 6) == 0.12
    finally:
        emulator.close()


def test_a_reply_stops_the_emulator_until_the_host_has_it_in_hand(tmp_path):
    """The reply goes out at 0.3 s, the bytes arrive late: the wait still ends at 0.3 s, not at its
    limit, with the bytes in hand."""
    arrived = threading.Event()

    def reply_at_300_ms(sim_us: int) -> int:
        if sim_us == 300_000:
            threading.Timer(0.3, lambda: (host.received(5), arrived.set())).start()
            return 5
        return 0

    emulator = ToyEmulator(tmp_path / "clock", reply_at_300_ms)
    try:
        host = SharedClock(tmp_path / "clock")
        assert host.wait_until(arrived.is_set, timeout_s=2.0)
        assert host.now() == 0.3
        assert host._slots[Slot.HOST_RX] == 0  # it stopped for the report made before the reply
    finally:
        emulator.close()


def test_bytes_that_never_arrive_are_given_up_on_after_the_settle_time(tmp_path, monkeypatch):
    monkeypatch.setattr(clock, "SETTLE_S", 0.2)
    emulator = ToyEmulator(tmp_path / "clock", lambda sim_us: 7 if sim_us == 100_000 else 0)  # 7 bytes lost
    try:
        host = SharedClock(tmp_path / "clock")
        started = time.monotonic()
        assert host.wait_until(lambda: False, timeout_s=0.2) is False
        assert time.monotonic() - started >= 0.2 and round(host.now(), 6) == 0.22  # it went on past the loss
        host.sleep(0.1)  # and does not wait for those bytes again
        assert round(host.now(), 6) == 0.34
    finally:
        emulator.close()


def test_a_wait_on_an_emulator_that_never_stops_for_it_gives_up_instead_of_hanging(tmp_path):
    ClockFile(tmp_path / "clock").publish(3_000_000)  # an emulator that died at 3 s
    host = SharedClock(tmp_path / "clock", frozen_after_s=0.3)
    started = time.monotonic()
    assert host.wait_until(lambda: False, timeout_s=1.0) is False
    assert time.monotonic() - started >= 0.3 and host.now() == 3.0


def test_the_host_attaches_by_its_pid_detaches_on_close_and_each_host_has_its_own_session(tmp_path):
    emulator = ClockFile(tmp_path / "clock")
    assert emulator.host() is None
    first = SharedClock(tmp_path / "clock", frozen_after_s=0.05)
    assert emulator.host().pid == os.getpid()
    first.detach()
    assert emulator.host() is None
    second = SharedClock(tmp_path / "clock", frozen_after_s=0.05)
    assert second.session() != first.session()
    # A fresh emulator sees the same sessions in the same order: a rerun sends the same bytes.
    again = tmp_path / "again"
    ClockFile(again)
    assert SharedClock(again, frozen_after_s=0.05).session() == first.session()


def test_a_process_is_alive_until_it_exits_even_unreaped():
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    assert alive(child.pid)
    child.stdin.close()
    deadline = time.monotonic() + 60
    while alive(child.pid) and time.monotonic() < deadline:  # exited, a zombie until waited for
        time.sleep(0.01)
    assert not alive(child.pid) and child.poll() == 0
    assert not alive(child.pid)


def test_the_links_threads_count_every_byte_they_write(tmp_path, monkeypatch):
    """The reader and the heartbeat both write: what the emulator reads only ever grows and
    ends at the sum, each write to the file made slow so that unguarded threads would land an
    older count after a newer one."""
    ClockFile(tmp_path / "clock")
    host = SharedClock(tmp_path / "clock", frozen_after_s=0.05)
    store, landed = clock.Slots.__setitem__, []

    def slow_store(slots, slot, value):
        time.sleep(0.001)
        store(slots, slot, value)
        if slot == Slot.HOST_WROTE:
            landed.append(value)

    monkeypatch.setattr(clock.Slots, "__setitem__", slow_store)
    threads, calls = 4, 25
    workers = [threading.Thread(target=lambda: [host.wrote(3) for _ in range(calls)]) for _ in range(threads)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    monkeypatch.undo()
    assert landed == sorted(landed) and landed[-1] == 3 * threads * calls


def test_a_slot_read_while_another_process_rewrites_it_is_always_a_value_written(tmp_path):
    """The writer stores two values that differ in every byte, as fast as it can; a torn
    store (half of one, half of the other, or the zeros ``struct.pack_into`` writes first)
    read even once fails."""
    ClockFile(tmp_path / "clock")
    a, b = 0x0102030405060708, 0x7172737475767778
    writer = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from allibot.core.clock import Slot, Slots\n"
            f"slots = Slots({str(tmp_path / 'clock')!r})\n"
            f"slots[Slot.SIM_US] = {a}\n"
            "slots[Slot.REPORT] = 1\n"
            f"while True: slots[Slot.SIM_US] = {a}; slots[Slot.SIM_US] = {b}",
        ]
    )
    try:
        slots = clock.Slots(tmp_path / "clock")
        while slots[Slot.REPORT] != 1:
            time.sleep(0.001)
        seen = {slots[Slot.SIM_US] for _ in range(300_000)}
    finally:
        writer.kill()
        writer.wait()
    assert seen <= {a, b} and seen, [hex(v) for v in seen - {a, b}][:5]


def test_a_second_host_only_reads_the_time_while_the_first_holds_the_emulator(tmp_path):
    ClockFile(tmp_path / "clock")
    attach = f"from allibot.core.clock import SharedClock; SharedClock({str(tmp_path / 'clock')!r}, 0.05)"
    first = subprocess.Popen(
        [sys.executable, "-c", f"{attach}; print(1, flush=True); input()"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert first.stdout.readline().strip() == "1"
        second = SharedClock(tmp_path / "clock", frozen_after_s=0.05)
        assert not second.lock_step
        second.wrote(10)
        second.detach()
        assert second._slots[Slot.HOST_PID] == first.pid  # the first still holds it
        assert second._slots[Slot.HOST_WROTE] == 0
    finally:
        first.kill()
        first.wait()
    assert SharedClock(tmp_path / "clock", frozen_after_s=0.05).lock_step  # the first is gone: it is free
