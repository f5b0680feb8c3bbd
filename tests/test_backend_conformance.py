"""One conformance suite, run over every simulation backend (the seam gait and episode rely on)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from allibot.core.interfaces import ControlCommand
from allibot.robot.geometry import JOINT_NAMES
from tests.backend_factory import SIM_BACKENDS, make_backend

DT = 0.02


@pytest.fixture(params=SIM_BACKENDS)
def built(request):
    """A backend and the config it was built from."""
    backend, cfg = make_backend(request.param)
    yield backend, cfg
    backend.close()


@pytest.fixture
def backend(built):
    return built[0]


def send(backend, targets) -> np.ndarray:
    """One control tick: the targets ``apply`` reports sent."""
    sent = backend.apply(ControlCommand(joint_targets_deg=np.asarray(targets, float), error_rad=0.0))
    backend.advance(DT)
    return sent


def hold(backend, targets, seconds):
    obs = None
    for _ in range(round(seconds / DT)):
        backend.apply(ControlCommand(joint_targets_deg=np.asarray(targets, float), error_rad=0.0))
        obs = backend.advance(DT)
    return obs


def limits_deg(robot) -> np.ndarray:
    """|θ| limit per joint by its name, read from the robot config (not from the geometry under test)."""

    def limit(joint: str) -> float:
        if joint.endswith("_hip"):
            return robot.leg.hip_limit_deg
        if joint.endswith("_knee"):
            return robot.leg.knee_limit_deg
        return robot.body_joint_limit_deg

    return np.array([limit(joint) for joint in JOINT_NAMES])


def servo_step_deg(cfg) -> float:
    """How far a servo turns in one control period at its speed, from the config."""
    return cfg.robot.servo.max_speed_deg_s / cfg.task.control_hz


def centroid(obs):
    return 0.5 * (obs.red_xy + obs.green_xy)


def test_seeded_reset_reproduces_the_same_episode(backend):
    targets = np.zeros(12)
    targets[4:8] = 15.0
    runs = []
    for seed in (7, 7, 8):
        backend.reset(seed)
        runs.append(centroid(hold(backend, targets, 1.0)))
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-9)
    assert np.linalg.norm(runs[0] - runs[2]) > 1e-4


def test_start_pose_is_at_the_course_origin_heading_forward(backend):
    for seed in range(5):
        obs = backend.reset(seed)
        assert np.linalg.norm(centroid(obs)) < 0.02
        d = obs.red_xy - obs.green_xy
        assert abs(math.degrees(math.atan2(d[1], d[0]))) < 3.0
        assert obs.time == pytest.approx(0.0)
        assert obs.tilt_deg < 3.0


def test_observed_markers_agree_with_the_body(backend):
    obs = backend.reset(0)
    g = backend.geometry
    # Both markers sit on the torsos at a fixed distance apart (zero pose, gap included).
    expected = abs(g.red_marker.pos[0] - (g.links[2].pos[0] + g.green_marker.pos[0]))
    assert np.linalg.norm(obs.red_xy - obs.green_xy) == pytest.approx(expected, abs=0.003)


def test_a_robot_standing_still_stays_put(backend):
    start = centroid(backend.reset(3))
    obs = hold(backend, np.zeros(12), 5.0)
    assert np.linalg.norm(centroid(obs) - start) < 0.005
    assert obs.tilt_deg < 3.0 and obs.finite


def test_joint_targets_are_tracked_within_servo_speed(backend):
    backend.reset(0)
    target = np.zeros(12)
    target[JOINT_NAMES.index("front_left_hip")] = 30.0
    angles, prev = [], None
    for _ in range(round(1.0 / DT)):
        backend.apply(ControlCommand(joint_targets_deg=target, error_rad=0.0))
        obs = backend.advance(DT)
        angle = obs.joints_deg[JOINT_NAMES.index("front_left_hip")]
        if prev is not None:
            angles.append((angle - prev) / DT)
        prev = angle
    max_speed = backend.geometry.servo.max_speed_deg_s
    assert prev == pytest.approx(30.0, abs=2.0)
    assert max(angles) <= 1.2 * max_speed


ALTERNATE = np.resize([1.0, -1.0], len(JOINT_NAMES))  # every other joint the other way


def test_apply_returns_a_target_within_the_limits_unchanged(built):
    backend, cfg = built
    step, limits = servo_step_deg(cfg), limits_deg(cfg.robot)
    backend.reset(0)
    near = 0.5 * step * ALTERNATE  # less than one servo step from the rest pose
    np.testing.assert_allclose(send(backend, near), near, rtol=0, atol=1e-9)
    inside = 0.8 * limits * ALTERNATE  # reached within limits: then sent as it is, tick after tick
    for _ in range(math.ceil(limits.max() / step) + 1):
        send(backend, inside)
    for _ in range(3):
        np.testing.assert_allclose(send(backend, inside), inside, rtol=0, atol=1e-9)


def test_apply_returns_a_step_beyond_the_servo_speed_slew_limited(built):
    backend, cfg = built
    step = servo_step_deg(cfg)
    backend.reset(0)
    far = 3.0 * step * ALTERNATE
    np.testing.assert_allclose(send(backend, far), step * ALTERNATE, rtol=0, atol=1e-9)
    np.testing.assert_allclose(send(backend, far), 2.0 * step * ALTERNATE, rtol=0, atol=1e-9)
    np.testing.assert_allclose(send(backend, -far), step * ALTERNATE, rtol=0, atol=1e-9)  # reversing too


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["above_plus_limit", "below_minus_limit"])
def test_apply_returns_targets_beyond_a_limit_clipped_to_it_and_the_joints_stay_inside(built, side):
    backend, cfg = built
    step, limits = servo_step_deg(cfg), limits_deg(cfg.robot)
    backend.reset(0)
    beyond = side * (limits + 30.0)
    previous = np.zeros(len(JOINT_NAMES))
    for _ in range(math.ceil(limits.max() / step) + 5):
        sent = send(backend, beyond)
        assert np.all(np.abs(sent) <= limits + 1e-9)
        assert np.all(np.abs(sent - previous) <= step + 1e-9)
        previous = sent
    np.testing.assert_allclose(sent, side * limits, rtol=0, atol=1e-9)
    obs = hold(backend, beyond, 0.5)
    assert np.all(np.abs(obs.joints_deg) <= limits + 2.0), obs.joints_deg  # the engine holds them there


def test_state_stays_finite_under_a_fast_gait(backend):
    backend.reset(1)
    obs = None
    for k in range(round(4.0 / DT)):
        s = math.sin(2 * math.pi * k * DT / 0.5)
        backend.apply(ControlCommand(joint_targets_deg=np.full(12, 30.0 * s), error_rad=0.0))
        obs = backend.advance(DT)
    assert obs.finite and np.isfinite(obs.red_xy).all()


# The physical keys a calibration fits (docs/calibration.md): each moves every engine the documented way.
def joint_amplitude_deg(backend, joint: int, amplitude: float, period: float, seconds: float) -> float:
    """Peak-to-peak / 2 of a joint's measured angle over the last period of a sine command."""
    backend.reset(0)
    measured = []
    for k in range(round(seconds / DT)):
        targets = np.zeros(12)
        targets[joint] = amplitude * math.sin(2 * math.pi * k * DT / period)
        backend.apply(ControlCommand(joint_targets_deg=targets, error_rad=0.0))
        measured.append(backend.advance(DT).joints_deg[joint])
    last = np.array(measured[-round(period / DT) :])
    return float(last.max() - last.min()) / 2


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_servo_lag_shrinks_the_joint_amplitude_at_a_short_period(engine):
    # A first-order lag of τ = 0.1 s passes a 2.5 Hz sine at 1 / √(1 + (2π · 2.5 · 0.1)²) = 0.54 of its amplitude.
    amplitudes = {}
    for lag in (0.0, 0.1):
        backend, _ = make_backend(engine, f"robot.servo.lag_s={lag}")
        amplitudes[lag] = joint_amplitude_deg(backend, 0, 10.0, 0.4, 1.6)
        backend.close()
    assert amplitudes[0.0] > 7.0, amplitudes  # the ideal servo nearly follows
    assert amplitudes[0.1] < 0.75 * amplitudes[0.0], amplitudes


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_a_set_point_change_inside_the_deadband_does_not_move_the_joint(engine):
    moved = {}
    for step in (0.6, 2.0):
        backend, _ = make_backend(engine, "robot.servo.deadband_deg=1.0")
        backend.reset(0)
        targets = np.zeros(12)
        targets[0] = step
        moved[step] = float(hold(backend, targets, 0.6).joints_deg[0])
        backend.close()
    assert abs(moved[0.6]) < 0.3 and moved[2.0] > 1.5, moved


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_a_heavier_robot_floats_lower(engine):
    heights = {}
    for scale in (1.0, 1.3):
        backend, _ = make_backend(engine, "terrain=water", f"robot.mass_scale={scale}")
        backend.reset(0)
        heights[scale] = float(hold(backend, np.zeros(12), 1.0).height_m)
        backend.close()
    assert heights[1.3] < heights[1.0] - 0.002, heights


def test_mass_scale_scales_every_mass_of_the_robot():
    from allibot.config import compose_config
    from allibot.robot import build_geometry

    cfg = compose_config(["robot.mass_scale=1.15"])
    r = cfg.robot  # the total from the config itself, not from the geometry under test
    wheels = sum(len(link.wheels) for link in r.links)
    nominal = sum(link.mass for link in r.links) + 4 * (r.leg.thigh_mass + r.leg.shank_mass + r.leg.foot_mass)
    nominal += wheels * r.wheel.mass
    assert build_geometry(cfg.robot).total_mass == pytest.approx(1.15 * nominal)


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_feet_with_less_grip_trot_slower(engine):
    from allibot.config import load_config
    from allibot.env.experiment import Experiment

    speeds = {}
    for grip in (1.0, 0.5):
        experiment = Experiment.of(load_config([f"backend={engine}", f"robot.leg.foot_grip={grip}"]))
        params = experiment.params_with({"A_K": 15.0, "A_B": 30.0, "T": 4.0})
        speeds[grip] = experiment.evaluate_point(params, 1, point=0).mean_speed_cm_s
        experiment.close()
    assert speeds[0.5] < 0.97 * speeds[1.0], speeds


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_a_point_on_two_workers_gives_the_runs_of_one_worker_in_order(engine, monkeypatch):
    """``optimizer.workers``: the repeats on engines of their own, retries included, the same
    speeds and paths bit for bit and in the same order as one engine running them in turn."""
    import threading

    from allibot.config import load_config
    from allibot.env.experiment import Experiment

    runs, ran_on = {}, {}
    for workers in (1, 2):
        cfg = load_config([f"backend={engine}", f"optimizer.workers={workers}", "task.goal_distance_m=0.3"])
        experiment = Experiment.of(cfg)
        ran_on[workers] = set()  # (engine, thread) of each run, from the reset that starts it
        if workers == 1:
            reset = type(experiment.backend).reset

            def recording_reset(self, seed, reset=reset):
                ran_on[max(ran_on)].add((id(self), threading.get_ident()))
                return reset(self, seed)

            monkeypatch.setattr(type(experiment.backend), "reset", recording_reset)
        params = experiment.params_with({"A_B": 30.0, "T": 3.0})
        point = experiment.evaluate_point(params, 3, point=1)
        experiment.close()
        runs[workers] = [(e.status, e.speed_cm_s, e.travel_time_s, e.trajectory.tobytes()) for e in point.episodes]
    assert runs[2] == runs[1]
    ((_, serial_thread),) = ran_on[1]  # one engine, in the caller's thread
    assert serial_thread == threading.main_thread().ident
    engines, threads = {e for e, _ in ran_on[2]}, {t for _, t in ran_on[2]}
    assert len(engines) == 2 and len(threads) == 2, ran_on[2]  # two engines ran, on two threads
    assert threading.main_thread().ident not in threads
