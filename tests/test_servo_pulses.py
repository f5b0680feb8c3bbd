"""The firmware's Timer1 servo pulse schedule (servo_pulses.h), compiled on the host: widths, order, frame."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.firmware_build import compile_harness

TICKS_PER_US = 2
CHANNELS = 12


@pytest.fixture(scope="module")
def harness(tmp_path_factory) -> Path:
    return compile_harness("servo_pulses", tmp_path_factory.mktemp("firmware"))


def pulses(harness: Path, widths_us: dict[int, int], frames: int = 3) -> tuple[list[list[float]], list[float]]:
    """Replays the schedule's edges on 12 simulated pins: each channel's pulse widths (us)
    and the frame periods (us, from one rise of channel 0 to the next)."""
    commands = "".join(f"set {c} {us}\n" for c, us in widths_us.items()) + f"edges {frames * (CHANNELS + 1)}\n"
    out = subprocess.run([str(harness)], input=commands, capture_output=True, text=True, check=True).stdout
    high_since: dict[int, int] = {}
    widths: list[list[float]] = [[] for _ in range(CHANNELS)]
    frame_starts: list[int] = []
    now = 0
    for line in out.splitlines():
        low, high, ticks = (int(v) for v in line.split())
        if low >= 0:
            widths[low].append((now - high_since.pop(low)) / TICKS_PER_US)
        if high >= 0:
            assert not high_since, f"channel {high} rose while {list(high_since)} was still high"
            high_since[high] = now
            if high == 0:
                frame_starts.append(now)
        now += ticks
    periods = [(b - a) / TICKS_PER_US for a, b in zip(frame_starts, frame_starts[1:], strict=False)]
    return widths, periods


def test_each_channel_gets_its_width_once_per_20_ms_frame(harness):
    wanted = {c: 1000 + 80 * c for c in range(CHANNELS)}
    widths, periods = pulses(harness, wanted)
    assert [w[:2] for w in widths] == [[wanted[c]] * 2 for c in range(CHANNELS)]
    assert periods == [20000.0, 20000.0]


def test_widths_are_clamped_to_what_a_servo_takes(harness):
    widths, _ = pulses(harness, {0: 100, 1: 9000, 2: 1234})
    assert (widths[0][0], widths[1][0], widths[2][0], widths[3][0]) == (500, 2500, 1234, 1500)


def test_twelve_long_pulses_stretch_the_frame_instead_of_overlapping(harness):
    widths, periods = pulses(harness, {c: 2500 for c in range(CHANNELS)})
    assert all(w[0] == 2500 for w in widths)
    assert periods[0] == 12 * 2500 + 100 / TICKS_PER_US  # the pulses plus the ISR's shortest gap
