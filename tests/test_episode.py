"""Episodes on every simulation backend: the robot walks to its goal, and every end condition is clean."""

from __future__ import annotations

import numpy as np
import pytest

from allibot.env.episode import Task, run_episode, steering_for, task_from
from allibot.env.experiment import Experiment
from tests.backend_factory import SIM_BACKENDS
from tests.faults import FAULTS, with_fault


def walk(compose, *overrides, task: Task | None = None, fault=None, seed=0, gains=None, backend="mujoco"):
    cfg = compose(f"backend={backend}", *overrides)
    exp = Experiment.of(cfg)
    backend = exp.backend
    if fault is not None:
        with_fault(backend, FAULTS[fault][cfg.backend.name])
    params = exp.baseline_params
    steering = steering_for(cfg.guidance, cfg.robot, params)
    if gains == 0:
        steering.kp_body = steering.kd_body = steering.kp_leg = steering.kd_leg = 0.0
    return run_episode(backend, exp.gait, params, steering, task or exp.task, seed=seed)


@pytest.fixture(params=SIM_BACKENDS)
def engine(request):
    return request.param


def test_walks_to_the_goal_at_a_physical_speed(compose, engine):
    result = walk(compose, backend=engine)
    assert result.status == "reached", result.reason
    assert 1.0 <= result.speed_cm_s <= 25.0
    # Thesis 6.3, from the trajectory alone: the start's distance to the goal over the time it was reached.
    task = task_from(compose().task)
    start, (t_end, *end) = result.trajectory[0, 1:], result.trajectory[-1]
    assert np.linalg.norm(np.array(end) - task.goal_xy) <= task.acceptance_radius_m  # it did reach the goal
    assert result.travel_time_s == pytest.approx(t_end, abs=1e-6)
    assert result.speed_cm_s == pytest.approx(100.0 * np.linalg.norm(task.goal_xy - start) / t_end, rel=1e-6)
    x = result.trajectory[:, 1]
    assert x[-1] > 0.9 and np.all(np.diff(x[::50]) > -0.005)  # steady progress, no walking backwards


def test_speed_falls_as_the_slope_rises(compose, engine):
    speeds = [walk(compose, f"slope={s}", backend=engine).speed_cm_s for s in (-5, 0, 5)]
    assert speeds[0] > speeds[1] > speeds[2], speeds


def test_slip_is_slower_than_rough(compose, engine):
    assert walk(compose, "terrain=slip", backend=engine).speed_cm_s < walk(compose, backend=engine).speed_cm_s


@pytest.mark.parametrize("bearing", [30.0, -30.0])
def test_guidance_steers_to_a_goal_off_the_heading(compose, bearing):
    cfg = compose()
    task = Task(**{**task_from(cfg.task).__dict__, "goal_bearing_deg": bearing, "timeout_s": 90.0})
    steered = walk(compose, task=task)
    assert steered.status == "reached", steered.reason
    assert np.sign(steered.trajectory[-1, 2]) == np.sign(bearing)
    blind = walk(compose, task=task, gains=0)
    assert blind.status != "reached"


def test_body_phase_default_helps_and_its_opposite_hurts(compose):
    default = walk(compose).speed_cm_s
    still = walk(compose, "gait.params.A_B=0").speed_cm_s
    opposite = walk(compose, "gait.params.body_phase=0.4167").speed_cm_s
    assert default > 1.2 * still > 1.2 * opposite


def test_timeout_yields_progress_speed(compose, engine):
    cfg = compose()
    task = Task(**{**task_from(cfg.task).__dict__, "timeout_s": 4.0})
    result = walk(compose, task=task, backend=engine)
    assert result.status == "timeout" and not result.reached_goal
    assert 0.0 < result.speed_cm_s < 25.0
    assert result.travel_time_s == pytest.approx(4.0, abs=0.03)
    # Progress along the course (start -> goal), from the trajectory alone, over the timeout.
    start, end = result.trajectory[0, 1:], result.trajectory[-1, 1:]
    course = (task.goal_xy - start) / np.linalg.norm(task.goal_xy - start)
    progress = float(np.dot(end - start, course))
    assert result.displacement_m == pytest.approx(progress, abs=1e-9)
    t_end = result.trajectory[-1, 0]
    assert t_end == pytest.approx(task.timeout_s, abs=0.03) and result.travel_time_s == pytest.approx(
        t_end, abs=1e-6
    )
    assert result.speed_cm_s == pytest.approx(100.0 * progress / t_end, rel=1e-6)


def test_flip_ends_the_run_with_zero_speed(compose, engine):
    result = walk(compose, fault="flip", backend=engine)
    assert result.status == "flipped" and result.speed_cm_s == 0.0
    assert 1.0 <= result.travel_time_s < 1.2


def test_physics_blow_up_fails_the_run_without_raising(compose, engine):
    result = walk(compose, fault="blow_up", backend=engine)
    assert result.status == "failed" and result.speed_cm_s is None
    assert "diverged" in result.reason


def test_backends_agree_within_a_factor_of_two_on_rough_ground(compose):
    speeds = {name: walk(compose, backend=name).speed_cm_s for name in SIM_BACKENDS}
    assert max(speeds.values()) < 2.0 * min(speeds.values()), speeds


@pytest.mark.parametrize("name", SIM_BACKENDS)
def test_speed_rises_with_body_amplitude_on_every_backend(compose, name):
    speeds = [walk(compose, f"gait.params.A_B={a}", backend=name).speed_cm_s for a in (15, 30)]
    assert speeds[1] > speeds[0], speeds
