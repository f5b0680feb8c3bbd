"""The operator's live page (tracking.live=true), in real headless Chromium while an optimization runs on
the emulated robot (a real pty, a real MJPEG stream, the markers found by OpenCV), and in simulation
(the robot rendered on each engine); its camera picture, and the page left up once the run has ended."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest

from allibot.emulator import camera
from allibot.render.video import read_video
from tests.allibot_cli import TINY, assert_refused_in_one_line, python, read_record, start, with_ctrl_c, with_video
from tests.backend_factory import SIM_BACKENDS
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
    "tracking.live_linger_s=0",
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


def pictures_shown(dom: str) -> int:
    """The number of the camera picture the browser has loaded and shows (0: none)."""
    return int(re.search(r'id="camera"[^>]*data-shown="(\d+)"', dom).group(1))


def camera_picture(url: str) -> np.ndarray:
    with urllib.request.urlopen(f"{url}camera.jpg", timeout=30) as reply:
        assert reply.headers["Content-Type"] == "image/jpeg"
        picture = cv2.imdecode(np.frombuffer(reply.read(), np.uint8), cv2.IMREAD_COLOR)
    assert picture is not None
    return picture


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
        picture = camera_picture(url)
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
    # The camera: the browser shows the overhead camera's frames, a newer one at the second load.
    assert 0 < pictures_shown(first) < pictures_shown(second), (pictures_shown(first), pictures_shown(second))
    assert picture.shape == (camera.HEIGHT, camera.WIDTH, 3)  # the emulated camera's own frames


def test_a_live_port_that_is_not_a_port_is_one_line(tmp_path):
    assert_refused_in_one_line(tmp_path, "tracking.live=true tracking.live_port=70000", "tracking.live_port")


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_in_simulation_the_page_shows_the_robot_rendered_then_the_finished_run_and_its_video(tmp_path, engine):
    """The page's camera draws the simulated robot, and leaves the run's speeds as they are without it;
    once the run has ended the page stays up, says so, links the videos (MuJoCo's: PyBullet's
    TinyRenderer makes them too, at twenty times the cost), and Ctrl-C ends it."""
    video = engine == "mujoco"
    run = [f"backend={engine}", *TINY, "tracking.live=true", "tracking.live_port=0"]
    run += [f"tracking.video={str(video).lower()}", "tracking.live_linger_s=600"]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "allibot",
            *run,
            "tracking.live_linger_s=600",
            f"hydra.run.dir={tmp_path / 'live'}",
        ],
        cwd=tmp_path,
        env=with_video(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=with_ctrl_c,
    )
    try:
        url = live_url(proc)
        running = state_when(url, proc, lambda s: s["camera_frames"] > 0 and s["finished"] is None)
        assert running["camera_failure"] is None
        width, height = (480, 360) if engine == "mujoco" else (320, 240)
        picture = camera_picture(url)
        assert picture.shape == (height, width, 3) and picture.std() > 10  # a scene, not a blank
        ended = state_when(url, proc, lambda s: s["finished"] == "finished")
        dom = chromium(url, tmp_path / "profile", tmp_path / "finished.png", budget_ms=3000)
        videos = ["best.mp4", "baseline.mp4"] if video else []
        assert ended["videos"] == videos
        for name in videos:
            with urllib.request.urlopen(f"{url}video/{name}", timeout=30) as reply:
                assert reply.read() == (tmp_path / "live" / name).read_bytes()
        _, frames = read_video(tmp_path / "live" / "best.mp4") if video else (None, [])
        assert all(frame.shape == (480, 640, 3) for frame in frames)
        proc.send_signal(signal.SIGINT)  # Ctrl-C: the operator is done with the page
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert re.search(
        r"live page: the run finished; still served at http://\S+ for 600 s \(Ctrl-C ends it\)", stderr
    )
    text = visible_text(dom)
    assert "(run finished)" in text, text
    links = re.findall(r'<a href="/video/([^"]+)">', dom.split("<script")[0])
    assert links == videos, text
    assert ended["camera_frames"] > 1  # pictures were taken as the run went on
    assert pictures_shown(dom) == ended["camera_frames"]  # the page shows the last of them
    # The pictures changed nothing: the same optimization without the page measures the same speeds.
    out = python("-m", "allibot", f"backend={engine}", *TINY, f"hydra.run.dir={tmp_path / 'plain'}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]

    def speeds(record: dict) -> list:
        points = [record["baseline"], *record["trials"], record["confirmation"]]
        return [(p["speeds_cm_s"], p["travel_times_s"]) for p in points]

    assert speeds(read_record(tmp_path / "live")) == speeds(read_record(tmp_path / "plain"))


def test_the_live_camera_and_linger_keys_are_checked_in_one_line(tmp_path):
    assert_refused_in_one_line(tmp_path, "tracking.live_camera_fps=-1", "tracking.live_camera_fps")
    assert_refused_in_one_line(tmp_path, "tracking.live_linger_s=nan", "tracking.live_linger_s")
