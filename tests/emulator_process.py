"""``python -m allibot.emulator`` as a test's robot: started, read, stopped."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from pathlib import Path

from tests.allibot_cli import ROOT

GOAL = 0.4  # m: the tests' course, runs of about 8 s


@contextlib.contextmanager
def emulator_process(folder: Path, firmware: str, goal_m: float, speed: float = 1.0) -> Iterator[dict[str, str]]:
    """The emulator with ``--firmware firmware --speed speed``; yields what it printed (serial,
    camera, floor_map, clock), its HTTP base (``http``) and its stderr's file (``log``). At the
    end it is sent SIGTERM, and must exit 0 and leave no scratch folder."""
    floor_map = folder / "floor_map.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    log = (folder / "emulator.log").open("w")  # a file, not a pipe: a full pipe would block the emulator
    command = [sys.executable, "-m", "allibot.emulator", "--firmware", firmware, "--goal", str(goal_m)]
    command += ["--speed", str(speed)]
    proc = subprocess.Popen(
        [*command, "--floor-map", str(floor_map)], stdout=subprocess.PIPE, stderr=log, text=True, env=env
    )
    info = {}
    while len(info) < 4:
        line = proc.stdout.readline()
        assert line, (folder / "emulator.log").read_text()
        key, _, value = line.strip().partition(": ")
        info[key] = value
    info["http"] = info["camera"].rsplit("/", 1)[0]
    info["log"] = str(folder / "emulator.log")
    try:
        yield info
    finally:
        proc.terminate()
        code = proc.wait(timeout=10)
        log.close()
    # SIGTERM stops it as Ctrl-C does, its scratch folder (the clock's) removed.
    assert code == 0 and not Path(info["clock"]).parent.exists(), (code, (folder / "emulator.log").read_text())


def truth(emulator: dict[str, str]) -> dict:
    with urllib.request.urlopen(f"{emulator['http']}/truth", timeout=5) as reply:
        return json.loads(reply.read())


def backend_overrides(emulator: dict[str, str]) -> list[str]:
    """``backend=robot`` on this emulator, on its clock, with no operator prompts."""
    return [
        "backend=robot",
        f"backend.port={emulator['serial']}",
        f"backend.camera={emulator['camera']}",
        f"backend.floor_map={emulator['floor_map']}",
        f"backend.clock={emulator['clock']}",
        "backend.interactive=false",
    ]


def robot_args(emu: dict[str, str], tmp_path: Path, *extra: str) -> list[str]:
    """An allibot command line on this emulator, on the tests' course, its run folder in ``tmp_path``."""
    return [
        *backend_overrides(emu),
        f"task.goal_distance_m={GOAL}",
        "task.timeout_s=40",
        *extra,
        f"hydra.run.dir={tmp_path / 'run'}",
    ]


def fault_in_next_run(emu: dict[str, str], kind: str, seconds: float, after_start_s: float = 1.5) -> None:
    """The fault from ``after_start_s`` simulated seconds into the next run: the same point of
    the run however busy the machine is (a wall-clock trigger fell elsewhere under load)."""
    url = f"{emu['http']}/fault?kind={kind}&seconds={seconds}&after_start={after_start_s}"
    urllib.request.urlopen(url, timeout=30).read()


@contextlib.contextmanager
def cpu_hogs(count: int) -> Iterator[None]:
    """``count`` processes that keep a core busy each, killed at the end."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
