"""firmware/build.py: the sketch builds for the Nano with Debian's avr-gcc, runs in simavr, keeps its budgets."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.allibot_cli import ROOT

BUILD = ROOT / "firmware" / "build.py"


def run_build(out: Path, sketch: Path | None = None) -> subprocess.CompletedProcess:
    extra = ["--sketch", str(sketch)] if sketch else []
    return subprocess.run(
        [sys.executable, str(BUILD), "--out", str(out), *extra], capture_output=True, text=True, timeout=600
    )


def reading(stdout: str, name: str) -> int:
    return int(re.search(rf"^{name}\s+(\d+)", stdout, re.M)[1])


@pytest.mark.slow  # .ci/run builds and checks the budgets itself; the failing case below stays in every run
def test_the_firmware_builds_and_reports_sizes_stack_and_loop_time_within_budget(tmp_path):
    out = run_build(tmp_path)
    assert out.returncode == 0, out.stderr
    assert reading(out.stdout, "flash") <= 30_720
    assert reading(out.stdout, "RAM \\+ stack") <= 1_536
    assert reading(out.stdout, "worst loop") <= 160_000
    assert reading(out.stdout, "peak stack") > 100  # measured, not the painted RAM read back untouched
    assert (tmp_path / "allibot.hex").read_text().rstrip().endswith(":00000001FF")  # Intel HEX end record


def test_a_stack_buffer_too_big_for_the_ram_budget_fails_the_build(tmp_path):
    sketch = tmp_path / "allibot"
    shutil.copytree(ROOT / "firmware" / "allibot", sketch)
    ino = sketch / "allibot.ino"
    assert "uint8_t out[128];" in ino.read_text()
    ino.write_text(ino.read_text().replace("uint8_t out[128];", "uint8_t out[700];"))  # send()'s frame buffer
    out = run_build(tmp_path / "build", sketch)
    assert out.returncode == 1, out.stdout + out.stderr
    assert reading(out.stdout, "peak stack") > 700  # the stack measurement saw the buffer
    assert "over budget: RAM + stack" in out.stderr
