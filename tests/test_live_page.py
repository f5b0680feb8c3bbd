"""The operator's live page (tracking.live=true), in real headless Chromium while an optimization runs on
the emulated robot (a real pty, a real MJPEG stream, the markers found by OpenCV)."""

from __future__ import annotations

import json
import math
import re
import time
import urllib.error
import urllib.request

import pytest

from tests.allibot_cli import assert_refused_in_one_line, read_record, start
from tests.emulator_process import backend_overrides, emulator_process, truth
from tests.servers import chromium, visible_text

GOAL = 0.3  # m: runs of a few seconds in the emulator's real time
RUN = [
    "optimizer=sobol",
    "optimizer.max_evaluations=2",  # three runs of several seconds each: they outlast the two page loads
    "optimizer.seed_points=2",
    "optimizer.repeats=1",
    "optimizer.confirm_repeats=0",
    "task.timeout_s=40",
    "tracking.live=true",
    "tracking.live_port=0",
]


@pytest.fixture(scope="module")
def emulator(tmp_path_factory):
    with emulator_process(tmp_path_factory.mktemp("emulator"), "mirror", GOAL) as info:
        yield info


def live_url(proc) -> str:
    """The page's address, from the run's own line."""
    seen = []
    for line in proc.stderr:
        if found := re.search(r"live page: (http://\S+)", line):
            return found.group(1)
        seen.append(line)
    raise AssertionError(f"no live page line: the run ended with {proc.wait()}:\n{''.join(seen)}")


def updates(dom: str) -> int:
    return int(re.search(r'data-updates="(\d+)"', dom).group(1))


def to_precision_3(value: float) -> str:
    """JavaScript's ``value.toPrecision(3)``, for 1 <= |value| < 1000 (the page's parameters)."""
    return f"{value:.{2 - math.floor(math.log10(abs(value)))}f}"


def state_when(url: str, proc, condition, timeout: float = 600.0) -> dict:
    """Poll the page's ``/state.json`` until ``condition(state)``: the page is then loaded in a known state."""
    deadline, state = time.monotonic() + timeout, None
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"{url}state.json", timeout=30) as reply:
                state = json.loads(reply.read())
        except OSError:  # the run closed its page: it ended
            pass
        else:
            if condition(state):
                return state
        if proc.poll() is not None:
            raise AssertionError(
                f"the run ended (exit {proc.returncode}) before the page showed it; last: {state}"
            )
        time.sleep(0.02)
    raise TimeoutError(f"{url}: the state never met the condition; last: {state}")


def test_the_live_page_shows_the_robot_run_and_follows_it(emulator, tmp_path, capsys):
    robot = [*backend_overrides(emulator), f"task.goal_distance_m={GOAL}"]

    def robot_state() -> str:
        return truth(emulator)["state"]

    proc = start(tmp_path, *robot, *RUN, f"hydra.run.dir={tmp_path / 'run'}")
    try:
        url = live_url(proc)
        assert url.startswith("http://127.0.0.1:")  # the operator's machine only
        # Trial 1 is walking (the robot has its START): the next run, trial 2's first, loses its red marker.
        state_when(url, proc, lambda s: (s["point"] or "").startswith("trial 1") and robot_state() == "RUNNING")
        fault = f"{emulator['http']}/fault?kind=occlude&seconds=1.3&after_start=1.5"
        urllib.request.urlopen(fault, timeout=30).read()
        first = chromium(url, tmp_path / "profile-1", tmp_path / "live-1.png", budget_ms=3000)
        # Trial 2's first run failed and is being made again: its parameters, the best so far, the fault.
        state_when(
            url, proc, lambda s: s["last_fault"] is not None and s["red"] is not None and len(s["path"]) > 1
        )
        second = chromium(url, tmp_path / "profile-2", tmp_path / "live-2.png", budget_ms=3000)
        with pytest.raises(urllib.error.HTTPError) as refused:  # nothing on it can change the run
            urllib.request.urlopen(urllib.request.Request(url, b"stop", method="POST"), timeout=30)
        assert refused.value.code == 501
        _, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    with capsys.disabled():
        print(f"\nlive page screenshots: {tmp_path / 'live-1.png'}, {tmp_path / 'live-2.png'}")
    for dom in (first, second):
        text = visible_text(dom)
        assert re.search(r"point trial [12]/2 \[Sobol\]", text), text
        assert re.search(r"run \d of 1", text) and re.search(r"elapsed \d+\.\d s", text)
        assert "markers seen" in text and re.search(r"heading -?\d+ ?°", text)
        assert re.search(r"parameters A_K=\S+, A_B=\S+, T=\S+", text), text
        path = re.search(r'id="path"[^>]*points="([^"]*)"', dom).group(1)
        assert len(path.split()) > 1  # the path so far, drawn
    text = visible_text(second)
    (trial_2,) = read_record(tmp_path / "run")["trials"][1:]
    tuned = ("A_K", "A_B", "T")  # the trot's search space: the page shows the tuned parameters
    shown = ", ".join(f"{k}={to_precision_3(trial_2['params'][k])}" for k in tuned)
    assert "point trial 2/2 [Sobol]" in text and f"parameters {shown}" in text, (shown, text)
    assert re.search(r"best \d+\.\d\d cm/s after 2 evaluation", text), text  # the baseline's and trial 1's
    assert "last fault trial 2/2 [Sobol], run 1: red marker lost" in text, text
    assert any("red marker lost" in reason for reason in trial_2["retried_reasons"])
    assert updates(second) > updates(first)  # it follows the run as it proceeds
    assert visible_text(second) != visible_text(first)


def test_a_live_port_that_is_not_a_port_is_one_line(tmp_path):
    assert_refused_in_one_line(tmp_path, "tracking.live=true tracking.live_port=70000", "tracking.live_port")
