"""The typed record: records written by earlier versions load, round-trip and resume.

``tests/fixtures/f6b5592/`` holds what the code at commit f6b5592 wrote: an optimization
killed by SIGKILL during its first GP trial (with its config and trajectories) and an
evaluation. ``tests/fixtures/2ae6ba3/`` holds what the code at 2ae6ba3 wrote, the last before
a trial held its measurement instead of inheriting it: a finished optimization (K_E 3, one
repeat, a confirmation; with its config and trajectories) and an evaluation of two runs.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from allibot.record.results import (
    RESULT_FILE,
    Baseline,
    EvaluateResult,
    OptimizationResult,
    PointSummary,
    RunRecommendation,
    RunStatus,
    Trial,
    TrialStatus,
    from_json,
    load_result,
    save_result,
    to_json,
)
from allibot.report.study import main as report
from tests.allibot_cli import allibot, mlflow_runs, read_record

FIXTURES = Path(__file__).with_name("fixtures") / "f6b5592"
OLD_OPTIMIZATION = json.loads((FIXTURES / "optimize_result.json").read_text())
OLD_EVALUATION = json.loads((FIXTURES / "evaluate_result.json").read_text())
BEFORE_COMPOSITION = Path(__file__).with_name("fixtures") / "2ae6ba3"


def copied_run(fixtures: Path, tmp_path: Path) -> Path:
    """The fixtures' optimization as a run directory, its config pointed at a store under ``tmp_path``."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    shutil.copy(fixtures / "optimize_result.json", run_dir / RESULT_FILE)
    shutil.copytree(fixtures / "trajectories", run_dir / "trajectories")
    config = OmegaConf.load(fixtures / "config.yaml")
    config.tracking.uri = f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}"
    OmegaConf.save(config, run_dir / "config.yaml")
    return run_dir


def test_an_old_optimization_record_loads_typed():
    result = load_result(FIXTURES / "optimize_result.json")
    assert isinstance(result, OptimizationResult)
    assert result.status == RunStatus.RUNNING and result.header.mode == "optimize"
    assert [t.status for t in result.trials] == [TrialStatus.COMPLETED, TrialStatus.COMPLETED, TrialStatus.RUNNING]
    assert [t.generator for t in result.trials] == ["Sobol", "Sobol", "GP"]
    assert isinstance(result.baseline, Baseline)
    assert result.baseline.speed_cm_s == OLD_OPTIMIZATION["baseline"]["speed_cm_s"]
    assert result.best.speed_cm_s == max(t["mean_speed_cm_s"] for t in OLD_OPTIMIZATION["trials"][:2])
    first, second = (t["mean_speed_cm_s"] for t in OLD_OPTIMIZATION["trials"][:2])
    assert result.best_so_far() == [first, max(first, second), max(first, second)]


def test_saving_keeps_every_key_the_old_record_had(tmp_path):
    save_result(tmp_path / "result.json", load_result(FIXTURES / "optimize_result.json"))
    saved = json.loads((tmp_path / "result.json").read_text())
    assert set(saved) >= set(OLD_OPTIMIZATION)
    assert set(saved["baseline"]) >= set(OLD_OPTIMIZATION["baseline"])
    for old, new in zip(OLD_OPTIMIZATION["trials"], saved["trials"], strict=True):
        assert set(new) >= set(old)
        assert {k: new[k] for k in old} == old  # same values, same spelling
    assert {k: saved[k] for k in ("mode", "backend", "slope_deg", "improvement_factor")} == {
        k: OLD_OPTIMIZATION[k] for k in ("mode", "backend", "slope_deg", "improvement_factor")
    }
    assert {k: saved["best"][k] for k in OLD_OPTIMIZATION["best"]} == OLD_OPTIMIZATION["best"]


def test_todays_optimization_saves_byte_for_byte_as_it_was_written(tmp_path):
    written = (BEFORE_COMPOSITION / "optimize_result.json").read_text()
    result = load_result(BEFORE_COMPOSITION / "optimize_result.json")
    assert isinstance(result, OptimizationResult) and result.status == RunStatus.COMPLETED
    assert isinstance(result.baseline, Baseline) and result.confirmation.status == TrialStatus.COMPLETED
    assert [t.status for t in result.trials] == [TrialStatus.COMPLETED] * 3
    assert result.trials[0].measurement.speeds_cm_s == json.loads(written)["trials"][0]["speeds_cm_s"]
    save_result(tmp_path / RESULT_FILE, result)
    assert (tmp_path / RESULT_FILE).read_text() == written


def test_todays_evaluation_saves_as_it_was_written(tmp_path):
    """The same object (key order is not the contract: the measured point's keys come together now)."""
    written = json.loads((BEFORE_COMPOSITION / "evaluate_result.json").read_text())
    result = load_result(BEFORE_COMPOSITION / "evaluate_result.json")
    assert isinstance(result, EvaluateResult) and result.recommended_by is None
    assert result.measurement.speeds_cm_s == written["speeds_cm_s"] and result.reached_goal == [True, True]
    save_result(tmp_path / RESULT_FILE, result)
    assert json.loads((tmp_path / RESULT_FILE).read_text()) == written


def test_an_old_evaluation_loads_with_its_statuses_under_the_new_name():
    result = from_json(OLD_EVALUATION)
    assert isinstance(result, EvaluateResult)
    assert result.measurement.episode_statuses == OLD_EVALUATION["statuses"] == ["reached", "reached"]
    data = to_json(result)
    assert "statuses" not in data and data["episode_statuses"] == ["reached", "reached"]
    assert from_json(data) == result


def test_a_trial_ignores_keys_it_does_not_know_and_defaults_the_missing_ones():
    data = {**OLD_OPTIMIZATION, "trials": [{"params": {"A_K": 20.0}, "index": 1, "status": "running", "new": 1}]}
    (trial,) = from_json(data).trials
    assert trial == Trial(measurement=PointSummary(params={"A_K": 20.0}), index=1)


def test_an_evaluation_names_the_run_it_came_from_only_when_it_came_from_one():
    """Its point has no standard error, summary reason or cost; ``from_run`` and the prediction come
    together (a null prediction written as null)."""
    result = from_json(OLD_EVALUATION)
    assert not {"sem_cm_s", "reason", "seconds", "from_run", "predicted_speed_cm_s"} & set(to_json(result))
    result.recommended_by = RunRecommendation("/runs/contextual", None)
    data = to_json(result)
    assert data["from_run"] == "/runs/contextual" and data["predicted_speed_cm_s"] is None
    assert from_json(data) == result


@pytest.mark.parametrize("status", list(TrialStatus))
def test_statuses_are_written_as_the_plain_strings_scripts_compare(status, tmp_path):
    result = load_result(FIXTURES / "optimize_result.json")
    result.trials[0].status = status
    save_result(tmp_path / "result.json", result)
    assert json.loads((tmp_path / "result.json").read_text())["trials"][0]["status"] == status.value


def test_an_old_record_resumes_into_a_new_store(tmp_path):
    """A run killed under the old code, its folder copied to a machine with another store."""
    run_dir = copied_run(FIXTURES, tmp_path)
    out = allibot(f"resume={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "is not in" in out.stderr  # says once that it tracks the record in a new MLflow run
    record = read_record(run_dir)
    completed = [t for t in record["trials"] if t["status"] == "completed"]
    assert len(completed) == 5
    for old, new in zip(OLD_OPTIMIZATION["trials"][:2], completed[:2], strict=True):  # kept, now re-tracked
        assert {k: new[k] for k in old if k != "mlflow_run_id"} == {
            k: v for k, v in old.items() if k != "mlflow_run_id"
        }
    assert [t["status"] for t in record["trials"]].count("abandoned") == 1
    parents, children = mlflow_runs(tmp_path)
    assert len(parents) == 1 and parents[0].info.run_id == record["mlflow_run_id"]
    assert parents[0].data.tags["resumed_from_run"] == OLD_OPTIMIZATION["mlflow_run_id"]
    finished = sorted(c.info.run_id for c in children if c.info.status == "FINISHED")
    tracked = [record["baseline"]["mlflow_run_id"], record["confirmation"]["mlflow_run_id"]]
    assert finished == sorted([*tracked, *(t["mlflow_run_id"] for t in completed)])


def test_a_finished_run_moved_to_a_new_store_is_tracked_there_whole(tmp_path):
    """Every finished point of the record, the confirmation included, appears once in the new store."""
    first, moved = tmp_path / "first", tmp_path / "moved"
    first.mkdir()
    args = ["optimizer.max_evaluations=2", "optimizer.seed_points=1", "optimizer.repeats=1"]
    out = allibot(*args, "optimizer.confirm_repeats=1", "task.goal_distance_m=0.3", "hydra.run.dir=run", cwd=first)
    assert out.returncode == 0, out.stderr
    shutil.copytree(first / "run", moved / "run")
    config = OmegaConf.load(moved / "run" / "config.yaml")
    config.tracking.uri = f"sqlite:///{moved / 'outputs' / 'mlflow.db'}"
    OmegaConf.save(config, moved / "run" / "config.yaml")
    out = allibot(f"resume={moved / 'run'}", cwd=moved)
    assert out.returncode == 0, out.stderr
    record = read_record(moved / "run")
    _, children = mlflow_runs(moved)
    finished = sorted(c.info.run_id for c in children if c.info.status == "FINISHED")
    tracked = [record["baseline"]["mlflow_run_id"], record["confirmation"]["mlflow_run_id"]]
    assert finished == sorted([*tracked, *(t["mlflow_run_id"] for t in record["trials"])]) and len(finished) == 4


def test_todays_finished_run_resumes_into_a_new_store_and_is_reported(tmp_path):
    """Resumed elsewhere, the run is tracked anew and its record keeps everything but the MLflow ids."""
    run_dir = copied_run(BEFORE_COMPOSITION, tmp_path)
    out = allibot(f"resume={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "is not in" in out.stderr

    def without_ids(record: dict) -> dict:
        measured = ("baseline", "trials", "confirmation")
        points = [record["baseline"], *record["trials"], record["confirmation"]]
        return {
            **{k: v for k, v in record.items() if "mlflow_run_id" not in k and k not in measured},
            "points": [{k: v for k, v in p.items() if k != "mlflow_run_id"} for p in points],
        }

    written = json.loads((BEFORE_COMPOSITION / "optimize_result.json").read_text())
    record = read_record(run_dir)
    assert without_ids(record) == without_ids(written)
    _, children = mlflow_runs(tmp_path)
    finished = sorted(c.info.run_id for c in children if c.info.status == "FINISHED")
    points = [record["baseline"], *record["trials"], record["confirmation"]]
    assert finished == sorted(p["mlflow_run_id"] for p in points) and len(finished) == 5
    report([str(run_dir), "--out", str(tmp_path / "report"), "--no-mlflow"])
    page = (tmp_path / "report" / "report.md").read_text()
    assert f"{written['best']['speed_cm_s']:.2f}" in page


def test_a_trial_at_a_point_already_measured_says_which(tmp_path):
    """``repeat_of``: the earlier point (0: the baseline) a trial measures again, each tuned value within
    a thousandth of its range; with a context, at the same slope only."""
    from allibot.optim.record import RunRecord
    from allibot.record.results import ContextResult, Header

    def measured(params: dict[str, float]) -> PointSummary:
        return PointSummary(params=params, speeds_cm_s=[5.0], mean_speed_cm_s=5.0, episode_statuses=["reached"])

    space = {"A_K": [15.0, 30.0], "T": [3.0, 6.0]}
    result = OptimizationResult(Header("optimize", "mujoco", "rough", 0.0, "trot", 0), search_space=space)
    result.baseline = Baseline(measurement=measured({"A_K": 20.0, "T": 4.5, "A_H": 30.0}))
    record = RunRecord(tmp_path, result)
    record.trials.append(
        Trial(measurement=measured({"A_K": 30.0, "T": 3.0}), index=1, status=TrialStatus.COMPLETED)
    )
    abandoned = Trial(
        measurement=PointSummary(params={"A_K": 25.0, "T": 4.0}), index=2, status=TrialStatus.ABANDONED
    )
    record.trials.append(abandoned)
    again = record.begin_trial(3, {"A_K": 29.99, "T": 3.002}, "GP", None)
    fresh = record.begin_trial(4, {"A_K": 25.0, "T": 4.0}, "GP", None)  # where only an abandoned trial was
    baseline_again = record.begin_trial(5, {"A_K": 20.0, "T": 4.5}, "GP", None)
    assert (again.repeat_of, fresh.repeat_of, baseline_again.repeat_of) == (1, None, 0)
    from allibot.tracking.messages import repeated  # the end of the trial's terminal line

    assert [repeated(t, record.trials) for t in (again, fresh, baseline_again)] == [
        " (trial 1's point again)",
        "",
        " (the baseline again)",
    ]
    assert record.measured_index({"A_K": 29.98, "T": 3.0}, None) is None  # 0.02 > 15 / 1000
    assert record.measured_index({"A_K": 30.0, "T": 3.004}, None) is None  # 0.004 > 3 / 1000
    for trial in (again, fresh):  # measured: trial 4 is the third evaluation (trial 2 was abandoned)
        trial.measurement, trial.status = measured(trial.measurement.params), TrialStatus.COMPLETED
    at_fresh = record.begin_trial(6, {"A_K": 25.0, "T": 4.0}, "GP", None)
    assert at_fresh.repeat_of == 4 and repeated(at_fresh, record.trials) == " (trial 3's point again)"
    saved = to_json(result)["trials"]
    assert saved[2]["repeat_of"] == 1 and "repeat_of" not in saved[3]  # left out when null
    # With a context the slope is a coordinate too: the same gait at another slope is a new point.
    result.context = ContextResult("slope", range=[-5.0, 5.0], schedule=[-5.0, 5.0])
    result.trials[0].slope_deg = -5.0
    assert record.measured_index({"A_K": 30.0, "T": 3.0}, 5.0) is None
    assert record.measured_index({"A_K": 30.0, "T": 3.0}, -5.0) == 1
