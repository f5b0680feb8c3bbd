"""Failed runs are run again, and a point is judged only on its full set of valid runs.

Faults are injected into a real MuJoCo engine's physics (``tests/faults.py``): the state
blows up mid-run, which the episode reports as ``failed``.
"""

from __future__ import annotations

import threading

import pytest

from allibot.env.experiment import Experiment, episode_seed
from allibot.optim.run import run_optimize
from allibot.record.results import TrialStatus
from tests.faults import blow_up_first_runs

SHORT = ("task.goal_distance_m=0.3", "task.timeout_s=30")
ONE_ENGINE = "optimizer.workers=1"  # the faults are injected into the one engine a test patches


def test_a_failed_run_is_run_again_so_the_point_has_all_its_runs(compose):
    experiment = Experiment.of(compose(*SHORT, "optimizer.max_retries=2", ONE_ENGINE))
    blow_up_first_runs(experiment.backend, runs=1)
    point = experiment.evaluate_point(experiment.baseline_params, 2, point=0)
    experiment.close()
    assert [e.status for e in point.episodes] == ["reached", "reached"]
    assert [e.status for e in point.retried] == ["failed"]
    assert not point.failed and point.mean_speed_cm_s == pytest.approx(sum(point.speeds_cm_s) / 2)
    assert point.summary().retried_reasons[0].startswith("failed: ")


def test_a_run_that_keeps_failing_fails_the_point_after_its_retries(compose):
    experiment = Experiment.of(compose(*SHORT, "optimizer.max_retries=2", ONE_ENGINE))
    blow_up_first_runs(experiment.backend, runs=99)
    point = experiment.evaluate_point(experiment.baseline_params, 2, point=0)
    experiment.close()
    # The first repeat: one run and two retries, all failed; the point is failed, not judged on survivors.
    assert point.failed and point.mean_speed_cm_s is None
    assert len(point.retried) == 2 * 2 and [e.status for e in point.episodes] == ["failed", "failed"]


def test_retries_use_fresh_seeds_and_first_attempts_keep_theirs():
    assert episode_seed(0, 3, 1) == episode_seed(0, 3, 1, attempt=0)
    assert len({episode_seed(0, 3, 1, attempt=a) for a in range(3)}) == 3


def test_a_failed_seed_point_is_replaced_so_the_gp_starts_from_k_s_points(compose, tmp_path, monkeypatch):
    """Seed 0's second Sobol point has T = 5.57 s: every run of a gait slower than T = 5 s blows up."""
    from allibot.backends.mujoco_backend import MujocoBackend

    begin, advance = MujocoBackend.begin, MujocoBackend.advance

    def remember_period(self, gait_name, params, steering):
        self.period_s = params["T"]
        return begin(self, gait_name, params, steering)

    def blow_up_slow_gaits(self, duration):
        if getattr(self, "period_s", 0.0) > 5.0:
            self.data.qvel[0] = float("nan")
        return advance(self, duration)

    monkeypatch.setattr(MujocoBackend, "begin", remember_period)
    monkeypatch.setattr(MujocoBackend, "advance", blow_up_slow_gaits)
    cfg = compose(
        *SHORT,
        "optimizer.max_evaluations=4",
        "optimizer.seed_points=2",
        "optimizer.repeats=1",
        "optimizer.max_retries=1",
        "optimizer.confirm_repeats=0",
        f"tracking.uri=sqlite:///{tmp_path / 'mlflow.db'}",
    )
    result = run_optimize(cfg, tmp_path / "run")
    statuses = [(t.generator, t.status, t.measurement.params["T"] > 5.0) for t in result.trials]
    assert statuses[:3] == [
        ("Sobol", TrialStatus.COMPLETED, False),
        ("Sobol", TrialStatus.FAILED, True),  # spent an evaluation ...
        ("Sobol", TrialStatus.COMPLETED, False),  # ... and was replaced by the next Sobol point
    ]
    assert statuses[3][0] == "GP" and len(result.trials) == 4
    failed = result.trials[1].measurement
    assert failed.mean_speed_cm_s is None and len(failed.retried_reasons) == 1 and "failed" in failed.reason


def test_retries_on_two_workers_are_those_of_one_worker_in_order(compose, monkeypatch):
    """Repeat 1's first run blows up, on whichever engine runs it: the same runs and retries come back."""
    from allibot.backends.mujoco_backend import MujocoBackend

    reset, advance = MujocoBackend.reset, MujocoBackend.advance
    doomed = episode_seed(0, 0, 1)

    def remember_seed(self, seed):
        self.seed = seed
        ran_on[workers].add((id(self), threading.get_ident()))  # which engine, on which thread
        return reset(self, seed)

    def blow_up_doomed_run(self, duration):
        if self.seed == doomed:
            self.data.qvel[0] = float("nan")
        return advance(self, duration)

    monkeypatch.setattr(MujocoBackend, "reset", remember_seed)
    monkeypatch.setattr(MujocoBackend, "advance", blow_up_doomed_run)
    points, ran_on = {}, {1: set(), 2: set()}
    for workers in (1, 2):
        experiment = Experiment.of(compose(*SHORT, f"optimizer.workers={workers}"))
        point = experiment.evaluate_point(experiment.baseline_params, 3, point=0)
        experiment.close()
        points[workers] = [
            [(e.status, e.speed_cm_s, e.trajectory.tobytes()) for e in runs]
            for runs in (point.episodes, point.retried)
        ]
    assert [status for status, _, _ in points[1][1]] == ["failed"]
    assert points[2] == points[1]
    assert {thread for _, thread in ran_on[1]} == {threading.main_thread().ident} and len(ran_on[1]) == 1
    engines, threads = {e for e, _ in ran_on[2]}, {t for _, t in ran_on[2]}
    assert len(engines) == 2 and len(threads) == 2, ran_on[2]  # the 4 runs shared by two engines on two threads
