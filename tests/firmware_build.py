"""Compile a firmware host harness (firmware/tests/*.cpp) with g++, or the firmware itself for the AVR."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from allibot.hardware.firmware_build import FIRMWARE, Build, ToolMissing, build


def compile_harness(name: str, folder: Path) -> Path:
    compiler = shutil.which("g++")
    if compiler is None:
        pytest.fail("g++ is needed for the firmware tests (apt-get install g++)")
    binary = folder / name
    subprocess.run(
        [
            compiler,
            "-std=c++11",
            "-O2",
            "-Wall",
            "-Werror",
            "-o",
            str(binary),
            str(FIRMWARE / "tests" / f"{name}.cpp"),
        ],
        check=True,
    )
    return binary


def build_avr_firmware(folder: Path) -> Build:
    """firmware/allibot built for the Nano, with the simavr harness that runs it."""
    try:
        return build(FIRMWARE / "allibot", folder)
    except ToolMissing as exc:
        pytest.fail(f"the AVR toolchain is needed for the firmware tests: {exc}")
