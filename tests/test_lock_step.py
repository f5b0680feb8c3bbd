"""Lock-step (issue 33): an emulated robot optimization on the emulator's clock gives the same
trials, bit for bit, at the emulator's real-time speed and as fast as the host goes with two
CPU hogs beside it, on the firmware's Python mirror and on the AVR firmware in simavr."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.allibot_cli import read_record, succeed
from tests.emulator_process import GOAL, cpu_hogs, emulator_process, fault_in_next_run, robot_args

# A Sobol trial and a GP trial after the baseline, whose first run a fault fails and has made again.
OPTIMIZATION = (
    "optimizer.max_evaluations=2",
    "optimizer.seed_points=1",
    "optimizer.repeats=1",
    "optimizer.confirm_repeats=0",
)
# What a trial is: where, what each run gave, and what was run again.
MEASURED = ("params", "speeds_cm_s", "travel_times_s", "episode_statuses", "retried_reasons", "reason")


def trials(firmware: str, speed: float, hogs: int, folder: Path) -> list[dict]:
    folder.mkdir(parents=True)
    with emulator_process(folder, firmware, GOAL, speed=speed) as emulator, cpu_hogs(hogs):
        fault_in_next_run(emulator, "occlude", 3.0)
        succeed(*robot_args(emulator, folder, *OPTIMIZATION), cwd=folder)
    record = read_record(folder / "run")
    points = [record["baseline"], *record["trials"]]
    assert [p.get("status", "completed") for p in points] == ["completed"] * 3, record
    assert record["baseline"]["retried_reasons"], record  # the fault was there to be made up for
    return [{key: point[key] for key in MEASURED} for point in points]


@pytest.mark.parametrize("firmware", ["mirror", "avr"])
def test_the_trials_are_the_same_at_real_time_and_as_fast_as_the_host_goes_beside_two_cpu_hogs(firmware, tmp_path):
    real_time = trials(firmware, 1.0, 0, tmp_path / "real-time")
    loaded_and_fast = trials(firmware, 0.0, 2, tmp_path / "fast")
    assert loaded_and_fast == real_time
