"""The typed record: records written by earlier versions load, round-trip and resume.

``tests/fixtures/f6b5592/`` holds what the code at commit f6b5592 wrote: an optimization
killed by SIGKILL during its first GP trial (with its config and trajectories) and an
evaluation.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from allibot.record.results import (
    Baseline,
    EvaluateResult,
    OptimizationResult,
    RunStatus,
    TrialStatus,
    from_json,
    load_result,
    save_result,
    to_json,
)
from tests.allibot_cli import allibot, mlflow_runs, read_record

FIXTURES = Path(__file__).with_name("fixtures") / "f6b5592"
OLD_OPTIMIZATION = json.loads((FIXTURES / "optimize_result.json").read_text())
OLD_EVALUATION = json.loads((FIXTURES / "evaluate_result.json").read_text())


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


def test_an_old_evaluation_loads_with_its_statuses_under_the_new_name():
    result = from_json(OLD_EVALUATION)
    assert isinstance(result, EvaluateResult)
    assert result.episode_statuses == OLD_EVALUATION["statuses"] == ["reached", "reached"]
    data = to_json(result)
    assert "statuses" not in data and data["episode_statuses"] == ["reached", "reached"]
    assert from_json(data) == result


@pytest.mark.parametrize("status", list(TrialStatus))
def test_statuses_are_written_as_the_plain_strings_scripts_compare(status, tmp_path):
    result = load_result(FIXTURES / "optimize_result.json")
    result.trials[0].status = status
    save_result(tmp_path / "result.json", result)
    assert json.loads((tmp_path / "result.json").read_text())["trials"][0]["status"] == status.value


def test_an_old_record_resumes_into_a_new_store(tmp_path):
    """A run killed under the old code, its folder copied to a machine with another store."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    shutil.copy(FIXTURES / "optimize_result.json", run_dir / "result.json")
    shutil.copytree(FIXTURES / "trajectories", run_dir / "trajectories")
    config = OmegaConf.load(FIXTURES / "config.yaml")
    config.tracking.uri = f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}"
    OmegaConf.save(config, run_dir / "config.yaml")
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
