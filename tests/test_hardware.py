"""backend=robot against the emulator: a real pty, a real MJPEG stream, real OpenCV; faults end runs cleanly.

Every test runs against the Python mirror of the firmware and against the built firmware
in simavr (``--firmware avr``); the host runs on the emulator's clock (lock-step), and the
emulator as fast as the host goes (``--speed 0``).
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
import tty
import urllib.request
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import serial

from allibot.backends.robot_backend import PLACE_THE_ROBOT, OperatorAbort, RobotBackend
from allibot.config.compose import compose_config, load_config
from allibot.config.validate import warnings_for
from allibot.core.clock import SharedClock
from allibot.core.interfaces import Observation
from allibot.emulator.firmware import MirrorFirmware
from allibot.emulator.robot import CONTROL_DT, EmulatedRobot
from allibot.hardware.protocol import VERSION, Decoder, Message, Nack, Type
from allibot.robot.geometry import build_geometry
from tests.allibot_cli import (
    ROOT,
    allibot,
    mlflow_runs,
    python,
    read_record,
    start,
    succeed,
    wait_for_record,
    with_ctrl_c,
)
from tests.emulator_process import GOAL, backend_overrides, emulator_process, fault_in_next_run, robot_args, truth

FLOCK_IGNORED = Path(__file__).with_name("flock_ignored.py")
RADIUS = 0.05  # task.acceptance_radius_m, the host's and the emulator's default
# The camera's error on the marker centroid, on the floor (docs/hardware.md, section 8): the
# emulator draws each marker to the nearest pixel and the detector finds it within a pixel
# (tests/test_vision.py), under 1.5 px, 4 mm. The host ends a run as reached when its camera
# sees the centroid within r: the true centroid then came within r plus this.
CAMERA_ERROR_M = 0.005
# Host against true speed (docs/hardware.md): that error at the start and where the camera saw
# the goal (1.3 % + 1.4 % of the 0.4 m course to r), and its frames' stamps on the simulated
# clock (a frame and the lock-step lead, under 0.1 s at either end of a run of 4 s or more).
SPEED_TOLERANCE = 0.05


def assert_reached_at_the_true_speed(camera_speed_cm_s: float, true_run: dict) -> None:
    """A run the host counted as reached: truly at the goal, within the camera's error, and
    the host's speed the true one (the emulator's ground truth, computed like the host's)."""
    assert true_run["missed_m"] <= CAMERA_ERROR_M, true_run
    assert true_run["final_distance_m"] <= RADIUS + CAMERA_ERROR_M, true_run
    assert camera_speed_cm_s == pytest.approx(true_run["speed_cm_s"], rel=SPEED_TOLERANCE), true_run


@pytest.fixture(scope="module", params=["mirror", "avr"])
def emulator(request, tmp_path_factory):
    with emulator_process(tmp_path_factory.mktemp("emulator"), request.param, GOAL, speed=0) as info:
        yield info


def test_emulated_optimization_completes_and_camera_speeds_match_ground_truth(emulator, tmp_path):
    before = len(truth(emulator)["runs"])
    succeed(
        *robot_args(
            emulator, tmp_path, "optimizer.max_evaluations=4", "optimizer.repeats=1", "optimizer.confirm_repeats=1"
        ),
        cwd=tmp_path,
    )
    result = read_record(tmp_path / "run")
    assert result["backend"] == "robot" and len(result["trials"]) == 4
    assert all(t["status"] == "completed" for t in result["trials"])
    measured = [result["baseline"]["speeds_cm_s"][0]] + [t["speeds_cm_s"][0] for t in result["trials"]]
    measured += result["confirmation"]["speeds_cm_s"]  # the recommended point's fresh run
    for point in (result["baseline"], *result["trials"], result["confirmation"]):
        # The robot reports no supply current: its energy is null, and the record says why.
        assert point["mechanical_work_j"] == point["costs_of_transport"] == [None]
        assert point["mean_electrical_energy_j"] is None and "STATUS" in point["energy_note"]
    runs = truth(emulator)["runs"][before:]
    assert len(runs) == 5 + 1
    for camera, true_run in zip(measured, runs, strict=True):
        assert_reached_at_the_true_speed(camera, true_run)


def test_an_emulated_robot_optimization_starts_from_a_simulated_prior_and_links_it(emulator, tmp_path):
    """Sim first, then the robot over serial and camera with the simulation as its prior."""
    short = [f"task.goal_distance_m={GOAL}", "optimizer.repeats=1", "optimizer.confirm_repeats=1"]
    sim = tmp_path / "sim"
    succeed(*short, "optimizer.max_evaluations=3", f"hydra.run.dir={sim}", cwd=tmp_path)
    succeed(
        *robot_args(emulator, tmp_path, *short, "optimizer.max_evaluations=2", f"optimizer.prior={sim}"),
        cwd=tmp_path,
    )
    record, prior_record = read_record(tmp_path / "run"), read_record(sim)
    assert record["backend"] == "robot" and [t["generator"] for t in record["trials"]] == ["Sobol", "GP"]
    (source,) = record["prior"]["sources"]
    assert source["backend"] == "mujoco" and source["mlflow_run_id"] == prior_record["mlflow_run_id"]
    assert source["points"] == 1 + 3 + 1  # the simulation's baseline, trials and confirmation
    assert set(record["prior"]["weights"]) == {str(record["trials"][1]["index"])}
    parents, _ = mlflow_runs(tmp_path)
    (parent,) = [p for p in parents if p.info.run_id == record["mlflow_run_id"]]
    assert parent.data.tags["prior_runs"] == prior_record["mlflow_run_id"]
    assert parent.data.metrics["prior_weight"] == pytest.approx(record["prior"]["weight"])


@pytest.mark.parametrize(
    "kind, seconds, reason",
    [
        ("occlude", 3.0, "red marker lost"),
        ("stall", 3.0, "camera stalled"),
        ("silence", 2.0, "watchdog"),
        ("drop", 2.5, "serial link silent"),
    ],
)
def test_a_fault_fails_that_run_with_its_reason_and_the_run_is_made_again(
    emulator, tmp_path, kind, seconds, reason
):
    fault_in_next_run(emulator, kind, seconds)
    succeed(*robot_args(emulator, tmp_path, "mode=evaluate", "optimizer.repeats=1"), cwd=tmp_path)
    result = read_record(tmp_path / "run")
    # The faulted run, kept with its reason, then run again (twice if the fault outlasts the first retry).
    failed = result["retried_reasons"]
    assert failed and all(f.startswith("failed: ") and reason in f for f in failed), failed
    assert result["episode_statuses"] == ["reached"] and result["speeds_cm_s"][0] > 0


def test_corrupted_bytes_are_dropped_and_the_run_still_reaches_the_goal(emulator, tmp_path):
    fault_in_next_run(emulator, "corrupt", 0.8)
    succeed(*robot_args(emulator, tmp_path, "mode=evaluate", "optimizer.repeats=1"), cwd=tmp_path)
    assert read_record(tmp_path / "run")["episode_statuses"] == ["reached"]


def test_ctrl_c_sends_estop_first(emulator, tmp_path):
    estops = truth(emulator)["estops"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "allibot", *robot_args(emulator, tmp_path, "mode=evaluate")],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=with_ctrl_c,
    )
    deadline = time.monotonic() + 60
    while truth(emulator)["state"] != "RUNNING" and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr[-2000:]
    assert truth(emulator)["estops"] > estops
    deadline = time.monotonic() + 60  # the AVR says its state in its next STATUS
    while truth(emulator)["state"] not in ("ESTOPPED", "STOPPED") and time.monotonic() < deadline:
        time.sleep(0.05)
    assert truth(emulator)["state"] in ("ESTOPPED", "STOPPED")


@contextlib.contextmanager
def opened_without_the_lock(path: str) -> Iterator[int]:
    """The port as a program opens it that asks for no lock (nor sets it up): its descriptor."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        yield fd
    finally:
        os.close(fd)


def answer_to(fd: int, message: Message, timeout_s: float = 120.0) -> Message:
    """The robot's reply to ``message`` (VERSION to a HELLO, or the ACK or NACK naming it), sent
    again every few tenths of a second: another host reading the same port may take a reply first."""
    decoder, deadline = Decoder(), time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        os.write(fd, message.encode())
        resend_at = time.monotonic() + 0.3
        while time.monotonic() < resend_at:
            readable, _, _ = select.select([fd], [], [], 0.05)
            try:
                data = os.read(fd, 256) if readable else b""
            except BlockingIOError:  # the other reader of the port took the bytes
                data = b""
            for reply in decoder.feed(data):
                if reply.type is Type.VERSION and reply.seq == message.seq and message.type is Type.HELLO:
                    return reply
                if reply.type in (Type.ACK, Type.NACK) and reply.values[:2] == (int(message.type), message.seq):
                    return reply
    raise AssertionError(f"no answer to {message}")


@contextlib.contextmanager
def host_in_background(tmp_path: Path, *args: str) -> Iterator[subprocess.Popen]:
    """``start``, and the host killed if the test ends first: a host left running would go on
    reopening its port's path, which a later emulator's pty may be given."""
    host = start(tmp_path, *args)
    try:
        yield host
    finally:
        if host.poll() is None:
            host.kill()
            host.communicate()


def wait_for_state(emu, state: str, host: subprocess.Popen) -> None:
    deadline = time.monotonic() + 600  # wall seconds: a busy machine is slower, not red
    while truth(emu)["state"] != state:
        assert host.poll() is None and time.monotonic() < deadline, host.communicate()
        time.sleep(0.05)


def test_the_robot_refuses_a_second_host_that_ignores_the_lock_and_the_first_completes_every_trial(
    emulator, tmp_path
):
    optimization = ("optimizer.max_evaluations=2", "optimizer.seed_points=2", "optimizer.repeats=1")
    with host_in_background(
        tmp_path, *robot_args(emulator, tmp_path / "first", *optimization, "optimizer.confirm_repeats=0")
    ) as first:
        wait_for_state(emulator, "RUNNING", first)
        # A program that opens the port without asking for its lock and says HELLO: the robot says no.
        with opened_without_the_lock(emulator["serial"]) as fd:
            reply = answer_to(fd, Message(Type.HELLO, 9, session=0x5EC0DD))
        assert reply.values == (int(Type.HELLO), 9, int(Nack.IN_USE))
        # allibot doing the same (no backend.clock: two hosts on one clock would both steer the lock-step).
        second_args = robot_args(emulator, tmp_path / "second", "mode=evaluate")
        second_args.remove(f"backend.clock={emulator['clock']}")
        second = python(str(FLOCK_IGNORED), "--", *second_args, cwd=tmp_path)
        assert second.returncode == 2, second.stderr
        assert second.stderr.strip().splitlines() == [
            f"allibot: error: backend.port: the robot on {emulator['serial']} is in use by another host"
            " (one host per robot)"
        ]
        assert not (tmp_path / "second" / "run" / "result.json").exists()
        _, stderr = first.communicate(timeout=1800)
    assert first.returncode == 0, stderr[-3000:]
    record = read_record(tmp_path / "first" / "run")
    points = [record["baseline"], *record["trials"]]
    assert len(points) == 3 and all(p["status"] == "completed" and p["speeds_cm_s"][0] > 0 for p in points), record


def test_a_trial_whose_host_is_killed_after_a_failed_run_keeps_that_run_in_the_record(emulator, tmp_path):
    """A run that failed is saved as it ends: a kill -9 during the retries loses it not, and the
    resumed record's abandoned trial still says what the robot ran."""
    optimization = ("optimizer.max_evaluations=1", "optimizer.seed_points=1", "optimizer.repeats=1")
    run_dir = tmp_path / "run"
    with host_in_background(
        tmp_path, *robot_args(emulator, tmp_path, *optimization, "optimizer.confirm_repeats=0")
    ) as host:
        wait_for_record(run_dir, host, lambda r: r["trials"])
        # The red marker hidden from now for longer than a run's start waits for both markers: the
        # run under way fails (its start, or the run once the marker is lost for a second).
        urllib.request.urlopen(f"{emulator['http']}/fault?kind=occlude&seconds=6", timeout=30).read()
        seen = wait_for_record(run_dir, host, lambda r: r["trials"][0]["retried_reasons"])["trials"][0]
        host.kill()
        host.communicate(timeout=60)
    assert seen["status"] == "running", seen
    kept = read_record(run_dir)["trials"][0]["retried_reasons"]
    assert kept[: len(seen["retried_reasons"])] == seen["retried_reasons"]
    assert all(r.startswith("failed: ") and "marker" in r for r in kept), kept
    succeed(f"resume={run_dir}", cwd=tmp_path)
    abandoned, replacement = read_record(run_dir)["trials"]
    assert abandoned["status"] == "abandoned" and abandoned["retried_reasons"] == kept
    assert replacement["status"] == "completed" and replacement["index"] == abandoned["index"] + 1


def test_a_killed_host_lets_the_robot_go_after_the_watchdog_time(emulator, tmp_path):
    with host_in_background(tmp_path, *robot_args(emulator, tmp_path / "first", "mode=evaluate")) as first:
        wait_for_state(emulator, "RUNNING", first)
        first.kill()  # SIGKILL: no ESTOP, no goodbye
        first.communicate(timeout=60)
    # Another host, asking until the robot takes it: refused at most while the dead host's
    # last frame is younger than the watchdog time, then accepted.
    with opened_without_the_lock(emulator["serial"]) as fd:
        hello, reply = Message(Type.HELLO, 1, session=0xD0D0), None
        deadline = time.monotonic() + 120
        while reply is None or reply.type is Type.NACK:
            assert time.monotonic() < deadline, reply
            time.sleep(0.05)  # no hurry: the robot's clock decides
            reply = answer_to(fd, hello)
            assert reply.type is Type.VERSION or reply.values[2] == Nack.IN_USE, reply
    assert reply.values[0] == VERSION


def test_a_port_with_no_robot_is_one_clear_line(tmp_path):
    (tmp_path / "floor_map.json").write_text(json.dumps({"pixel_to_floor": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}))
    out = allibot(
        "mode=evaluate",
        "backend=robot",
        "backend.port=/dev/nonexistent-allibot",
        f"backend.floor_map={tmp_path / 'floor_map.json'}",
        "backend.interactive=false",
        cwd=tmp_path,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "backend.port" in lines[0], out.stderr


def test_emulator_floor_map_file_exists(emulator):
    assert Path(emulator["floor_map"]).exists()


def test_the_operator_is_asked_through_the_prompt_the_backend_is_given(emulator, compose):
    cfg = compose(*backend_overrides(emulator))
    config = replace(cfg.backend, interactive=True)
    answers, asked = iter(["s", "a"]), []

    def operator(question: str) -> str:
        asked.append(question)
        return next(answers)

    with RobotBackend(config, build_geometry(cfg.robot), 1.0 / cfg.task.control_hz, prompt=operator) as backend:
        assert backend.reset(seed=0).fault == "run skipped by the operator"
        with pytest.raises(OperatorAbort):
            backend.reset(seed=0)
    assert asked == [PLACE_THE_ROBOT, PLACE_THE_ROBOT]


def test_the_floor_maps_old_key_is_read_for_one_release_with_a_one_line_warning(compose):
    overrides = ("backend=robot", "backend.calibration=old.json")
    assert compose(*overrides).backend.floor_map == "old.json"
    (warning,) = [w for w in warnings_for(compose_config(list(overrides))) if w.startswith("backend.calibration")]
    assert "backend.floor_map" in warning and "\n" not in warning


@pytest.fixture(scope="module")
def avr_emulator(tmp_path_factory):
    with emulator_process(tmp_path_factory.mktemp("avr-emulator"), "avr", GOAL, speed=0) as info:
        yield info


def test_a_run_on_the_avr_firmware_reaches_the_goal_at_the_true_speed_and_keeps_its_port_to_itself(
    avr_emulator, tmp_path
):
    extra = ("mode=evaluate", "optimizer.repeats=1", "guidance.kd_body=0.2")
    run = start(tmp_path, *robot_args(avr_emulator, tmp_path / "first", *extra))
    deadline = time.monotonic() + 120
    while truth(avr_emulator)["state"] != "RUNNING" and time.monotonic() < deadline:
        time.sleep(0.05)
    # A second program on the port while the run holds it: refused, the run unharmed.
    second = allibot(*robot_args(avr_emulator, tmp_path / "second", "mode=evaluate"), cwd=tmp_path)
    assert second.returncode == 2
    assert second.stderr.strip().splitlines() == [
        f"allibot: error: backend.port: {avr_emulator['serial']} is in use by another program (one host per robot)"
    ]
    with pytest.raises(serial.SerialException, match="exclusively lock"):
        serial.Serial(avr_emulator["serial"], exclusive=True)  # any program that asks for the port alone
    _, stderr = run.communicate(timeout=1800)
    assert run.returncode == 0, stderr[-3000:]
    result = read_record(tmp_path / "first" / "run")
    (true_run,) = truth(avr_emulator)["runs"]
    assert result["episode_statuses"] == ["reached"]
    assert_reached_at_the_true_speed(result["speeds_cm_s"][0], true_run)
    assert true_run["steering"]["kd_body"] == pytest.approx(0.2)  # every gain reached the firmware


def test_the_ground_truth_states_a_run_the_camera_saw_reach_the_goal_before_the_true_centroid(tmp_path):
    """The host stops a run on its camera's view, which may see the goal reached a few mm
    before the true centroid is within r: that run too has its true speed (to its closest
    approach), and says by how much it missed r. One truly within r is timed when it got there."""
    robot = EmulatedRobot(
        load_config(["mode=evaluate"]),
        lambda geometry: MirrorFirmware(0.5, geometry.joint_limits_deg),
        GOAL,
        RADIUS,
        tmp_path / "clock",
    )
    try:
        for centroids in ([0.2, GOAL - RADIUS - 0.003], [0.2, GOAL - RADIUS + 0.002, GOAL - RADIUS + 0.01]):
            robot.obs = Observation(1.0, np.array([0.1, 0.0]), np.array([-0.1, 0.0]))  # the centroid at 0
            robot.keep_books(Message(Type.START))
            for t, x in enumerate(centroids, start=2):
                robot.obs = Observation(float(t), np.array([x + 0.1, 0.0]), np.array([x - 0.1, 0.0]))
                robot.track_run()
            robot.keep_books(Message(Type.STOP))
    finally:
        os.close(robot.master)
        os.close(robot.slave_fd)
    short, reached = robot.truth
    assert short["reached_t"] is None and short["closest_t"] == 3.0
    assert short["missed_m"] == pytest.approx(0.003) and short["final_distance_m"] == pytest.approx(RADIUS + 0.003)
    assert short["speed_cm_s"] == pytest.approx(100 * GOAL / (3.0 - 1.0))
    assert reached["reached_t"] == 3.0 and reached["closest_t"] == 4.0 and reached["missed_m"] == 0.0
    assert reached["speed_cm_s"] == pytest.approx(100 * GOAL / (3.0 - 1.0))


def test_the_robot_refuses_a_frame_of_the_old_protocol_with_a_nack_and_says_so(emulator):
    with serial.Serial(emulator["serial"], exclusive=True, timeout=0.1) as port:
        port.write(Message(Type.SET_GAIT, 77, version=1).encode())  # what a version-1 host sends
        decoder, nacks, deadline = Decoder(), [], time.monotonic() + 60
        while not nacks and time.monotonic() < deadline:
            nacks = [m for m in decoder.feed(port.read(256)) if m.type is Type.NACK]
    assert nacks and nacks[0].values == (int(Type.SET_GAIT), 77, int(Nack.BAD_VERSION))
    assert (
        f"allibot.emulator: refused SET_GAIT of protocol 1: the robot speaks {VERSION}"
        in Path(emulator["log"]).read_text()
    )


def test_a_robot_of_the_old_protocol_is_refused_in_one_line(tmp_path):
    master, slave = os.openpty()
    tty.setraw(slave)
    port, stop = os.ttyname(slave), threading.Event()

    def old_robot() -> None:  # version 1: the host's frames are not its own; its STATUS goes out at 10 Hz
        while not stop.is_set():
            os.write(master, Message(Type.STATUS, 0, (0, 0.0, 0, *[0] * 12), version=1).encode())
            with contextlib.suppress(BlockingIOError):
                os.read(master, 4096)
            time.sleep(0.1)

    os.set_blocking(master, False)
    threading.Thread(target=old_robot, daemon=True).start()
    (tmp_path / "floor_map.json").write_text(json.dumps({"pixel_to_floor": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}))
    try:
        out = allibot(
            "mode=evaluate",
            "backend=robot",
            f"backend.port={port}",
            f"backend.floor_map={tmp_path / 'floor_map.json'}",
            "backend.interactive=false",
            cwd=tmp_path,
        )
    finally:
        stop.set()
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        f"allibot: error: backend.port: the robot on {port} speaks protocol 1, this host {VERSION}: flash the"
        " firmware of this release (README, On the real robot)"
    ]


def test_the_emulator_stands_still_for_its_host_and_runs_on_once_the_host_is_gone(emulator, tmp_path):
    clock = SharedClock(emulator["clock"])  # a host attaches: the robot stops where it is
    try:
        held_at = clock.now()
        time.sleep(0.5)
        assert clock.now() == held_at  # a host that stopped to think is waited for, however long
        clock.sleep(0.1)  # the host lets it run 0.1 s: it stops at the first tick past that
        assert round(clock.now() - held_at, 6) == round(0.1 + CONTROL_DT, 6)
        time.sleep(0.5)
        assert round(clock.now() - held_at, 6) == round(0.1 + CONTROL_DT, 6)
    finally:
        clock.detach()  # the host lets the robot go: it keeps the wall clock again
    wait_for_simulated_time(clock, held_at + 0.5)
    # A host killed while it holds the robot: the emulator sees its process gone and runs on.
    attach = (
        f"from allibot.core.clock import SharedClock; SharedClock({emulator['clock']!r}); print(1, flush=True)"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", f"{attach}; input()"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert holder.stdout.readline().strip() == "1"
    held_at = clock.now()
    time.sleep(0.3)
    assert clock.now() == held_at
    holder.kill()
    holder.wait()
    wait_for_simulated_time(clock, held_at + 0.5)


def wait_for_simulated_time(clock: SharedClock, t: float) -> None:
    deadline = time.monotonic() + 60  # wall seconds: a busy machine is slower, not red
    while clock.now() < t - 1e-9 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert clock.now() >= t - 1e-9


def test_the_avr_firmware_without_its_toolchain_is_one_line(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PATH": str(tmp_path)}  # no avr-gcc on it
    out = subprocess.run(
        [sys.executable, "-m", "allibot.emulator", "--firmware", "avr"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "allibot.emulator: error: --firmware avr: avr-gcc not found: apt-get install gcc-avr avr-libc"
        " binutils-avr arduino-core-avr simavr libsimavr-dev"
    ]


class _Built(Exception):
    """Raised by the stand-in robot: the emulator got as far as building its robot."""


def test_the_emulator_plays_the_calibrated_model_a_calibration_file_names(tmp_path, monkeypatch):
    import allibot.emulator.__main__ as emulator_main

    calibrated = tmp_path / "calibrated.yaml"
    calibrated.write_text("robot.mass_scale: 1.2\nrobot.leg.foot_grip: 0.55\n")
    built = []

    def robot(config, *args):
        built.append(config)
        raise _Built

    monkeypatch.setattr(emulator_main, "EmulatedRobot", robot)
    with pytest.raises(_Built):
        emulator_main.main([f"calibration={calibrated}", "terrain=slip"])
    (config,) = built
    assert (config.robot.mass_scale, config.robot.leg.foot_grip, config.terrain.name) == (1.2, 0.55, "slip")
    nominal = build_geometry(load_config(["mode=evaluate"]).robot).total_mass
    emulated = EmulatedRobot(
        config, lambda g: MirrorFirmware(0.5, g.joint_limits_deg), GOAL, RADIUS, tmp_path / "c"
    )
    try:
        assert emulated.geometry.total_mass == pytest.approx(1.2 * nominal)
    finally:
        os.close(emulated.master)
        os.close(emulated.slave_fd)


def test_the_emulator_refuses_a_missing_calibration_file_in_one_line(tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "allibot.emulator", f"calibration={tmp_path / 'none.yaml'}"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
    )
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert "calibration: no file" in run.stderr
