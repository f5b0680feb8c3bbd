"""The operator's live page (tracking.live=true), in real headless Chromium while an optimization runs on
the emulated robot (a real pty, a real MJPEG stream, the markers found by OpenCV)."""

from __future__ import annotations

import re
import urllib.error
import urllib.request

import pytest

from tests.allibot_cli import assert_refused_in_one_line, start
from tests.servers import chromium, emulated_robot, visible_text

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
def robot(tmp_path_factory):
    with emulated_robot(tmp_path_factory.mktemp("emulator"), GOAL) as overrides:
        yield overrides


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


def test_the_live_page_shows_the_robot_run_and_follows_it(robot, tmp_path, capsys):
    proc = start(tmp_path, *robot, *RUN, f"hydra.run.dir={tmp_path / 'run'}")
    try:
        url = live_url(proc)
        assert url.startswith("http://127.0.0.1:")  # the operator's machine only
        first = chromium(url, tmp_path / "profile-1", tmp_path / "live-1.png", budget_ms=3000)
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
        point = re.search(r"point (baseline|trial \d/2 \[Sobol\])", text)
        assert point, text
        assert re.search(r"run \d of 1", text) and re.search(r"elapsed \d+\.\d s", text)
        assert "markers seen" in text and re.search(r"heading -?\d+ ?°", text)
        if point.group(1) != "baseline":
            assert re.search(r"parameters A_K=\S+, A_B=\S+, T=\S+", text)
        if re.match(r"trial 2", point.group(1)):  # after the first trial: the best-so-far curve
            assert re.search(r"best \d+\.\d\d cm/s after \d evaluation", text)
        path = re.search(r'id="path"[^>]*points="([^"]*)"', dom).group(1)
        assert len(path.split()) > 1  # the path so far, drawn
    assert updates(second) > updates(first)  # it follows the run as it proceeds
    assert visible_text(second) != visible_text(first)


def test_a_live_port_that_is_not_a_port_is_one_line(tmp_path):
    assert_refused_in_one_line(tmp_path, "tracking.live=true tracking.live_port=70000", "tracking.live_port")
