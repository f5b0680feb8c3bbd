"""Resume works wherever the run dies: a kill -9 or a Ctrl-C at each point of the loop, for every acquisition.

The points are exact (``tests/crash_runner.py`` fires at the Nth call of a public method)
and each test checks from the record that the run died where it meant to. After the
last resume: K_E completed trials, none run twice, every interrupted one listed as
abandoned, and MLflow holds each completed trial once.
"""

from __future__ import annotations

import functools
import os
import re
import signal
from concurrent.futures import ThreadPoolExecutor

import pytest

from allibot.config.schema import Acquisition
from tests.allibot_cli import (
    CLOSE_CHILD,
    EVALUATE,
    MULTI_OBJECTIVE,
    allibot,
    crash,
    mlflow_runs,
    read_record,
    start,
    wait_for_record,
)

K_E, K_S, CONFIRM = 5, 2, 2
SHORT = [
    f"optimizer.max_evaluations={K_E}",
    f"optimizer.seed_points={K_S}",
    f"optimizer.confirm_repeats={CONFIRM}",
    "optimizer.repeats=1",
    "task.goal_distance_m=0.3",
]
CLOSE_PARENT = "allibot.tracking.mlflow_tracker:MlflowTracker.finish_parent"
RESUME_HINT = "resume with: python -m allibot resume="


def running(record: dict) -> dict:
    (trial,) = [t for t in record["trials"] if t["status"] == "running"]
    return trial


def assert_resumed_to_the_full_budget(tmp_path, run_dir, kept: list[dict], abandoned: int) -> None:
    out = allibot(f"resume={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    record = read_record(run_dir)
    assert record["status"] == "completed"
    trials = record["trials"]
    completed = [t for t in trials if t["status"] == "completed"]
    assert len(completed) == K_E
    assert completed[: len(kept)] == kept  # what was done before the crashes, untouched
    assert len({t["index"] for t in trials}) == len(trials)  # no trial recorded twice
    assert [t["status"] for t in trials].count("abandoned") == abandoned
    assert all(
        t["status"] in ("completed", "abandoned") and (t["status"] == "completed" or t["reason"]) for t in trials
    )
    parents, children = mlflow_runs(tmp_path, record["mlflow_run_id"])
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    finished = [c for c in children if c.info.status == "FINISHED"]
    confirmation = record["confirmation"]
    assert confirmation["status"] == "completed" and len(confirmation["speeds_cm_s"]) == CONFIRM
    assert sorted(c.info.run_id for c in finished) == sorted(
        [record["baseline"]["mlflow_run_id"], confirmation["mlflow_run_id"]]
        + [t["mlflow_run_id"] for t in completed]
    )  # each completed trial once, closed, and the confirmation
    by_id = {c.info.run_id: c for c in children}
    assert all(by_id[t["mlflow_run_id"]].info.status == "KILLED" for t in trials if t["status"] == "abandoned")
    assert all(c.info.status in ("FINISHED", "KILLED") for c in children)


def completed(record: dict) -> list[dict]:
    return [t for t in record["trials"] if t["status"] == "completed"]


def kill_then_ctrl_c_in_gp_trials(folder, acquisition: str) -> None:
    run_dir = folder / "run"
    args = [*SHORT, f"optimizer.acquisition={acquisition}"]
    out = crash(EVALUATE, K_S + 2, "kill", *args, f"hydra.run.dir={run_dir}", cwd=folder)
    assert out.returncode == -signal.SIGKILL, out.stderr
    record = read_record(run_dir)
    assert running(record)["generator"] == "GP"  # killed inside the first GP trial
    kept = completed(record)

    out = crash(EVALUATE, 2, "sigint", f"resume={run_dir}", cwd=folder)  # the GP trial after the re-run
    assert out.returncode == 130, out.stderr
    assert "Traceback" not in out.stderr and f"{RESUME_HINT}{run_dir}" in out.stderr
    record = read_record(run_dir)
    assert record["status"] == "interrupted"
    assert record["trials"][-1]["status"] == "abandoned" and record["trials"][-1]["generator"] == "GP"
    assert_resumed_to_the_full_budget(folder, run_dir, kept, abandoned=2)


def kills_at_the_baseline_a_seed_point_before_mlflow_closes_and_in_the_summary(tmp_path):
    run_dir = tmp_path / "run"
    out = crash(EVALUATE, 1, "kill", *SHORT, f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert out.returncode == -signal.SIGKILL
    record = read_record(run_dir)
    assert record["baseline"] is None and record["baseline_mlflow_run_id"] and record["trials"] == []

    out = crash(EVALUATE, 2, "kill", f"resume={run_dir}", cwd=tmp_path)  # baseline again, then trial 1
    assert out.returncode == -signal.SIGKILL
    record = read_record(run_dir)
    assert record["baseline"]["status"] == "completed" and running(record)["generator"] == "Sobol"

    out = crash(CLOSE_CHILD, 2, "kill", f"resume={run_dir}", cwd=tmp_path)  # trial 2 saved, its run still open
    assert out.returncode == -signal.SIGKILL
    record = read_record(run_dir)
    last = record["trials"][-1]
    assert last["status"] == "completed"
    _, children = mlflow_runs(tmp_path, record["mlflow_run_id"])
    assert {c.info.run_id: c.info.status for c in children}[last["mlflow_run_id"]] == "RUNNING"
    kept = completed(record)

    out = crash(EVALUATE, 4, "kill", f"resume={run_dir}", cwd=tmp_path)  # trials 3-5, then the confirmation
    assert out.returncode == -signal.SIGKILL
    record = read_record(run_dir)
    assert len(completed(record)) == K_E and record["confirmation"]["status"] == "running"

    out = crash(CLOSE_PARENT, 1, "kill", f"resume={run_dir}", cwd=tmp_path)  # confirmed again, summary cut
    assert out.returncode == -signal.SIGKILL
    assert read_record(run_dir)["confirmation"]["status"] == "completed"
    assert_resumed_to_the_full_budget(tmp_path, run_dir, kept, abandoned=1)


def kills_in_a_gp_trial_and_the_confirmation_of_a_multi_objective_run(folder) -> None:
    """Speed and cost of transport: killed in the first qLogNEHVI trial, then once the front is on the
    record and its fastest point is being confirmed; the front is kept, not found again."""
    run_dir = folder / "run"
    out = crash(EVALUATE, K_S + 2, "kill", *SHORT, *MULTI_OBJECTIVE, f"hydra.run.dir={run_dir}", cwd=folder)
    assert out.returncode == -signal.SIGKILL, out.stderr
    record = read_record(run_dir)
    assert running(record)["generator"] == "GP"
    kept = completed(record)

    out = crash(EVALUATE, K_E - K_S + 1, "kill", f"resume={run_dir}", cwd=folder)  # the trials left, then confirm
    assert out.returncode == -signal.SIGKILL, out.stderr
    record = read_record(run_dir)
    assert record["confirmation"]["status"] == "running" and record["confirmation"]["source"] == "front"
    front = record["pareto_front"]
    assert front["points"]
    assert_resumed_to_the_full_budget(folder, run_dir, kept, abandoned=1)
    record = read_record(run_dir)
    assert record["pareto_front"] == front
    assert all(t["mean_cost_of_transport"] is not None for t in completed(record))
    assert (run_dir / "pareto.png").exists()


def comparison_strategy_resumes_after_two_kills(tmp_path, optimizer: str) -> None:
    """Killed in trial 2, then in trial 5: each interrupted point is measured once after its
    resume, and no point twice (a resume had drawn every interrupted point again)."""
    run_dir = tmp_path / "run"
    out = crash(EVALUATE, 3, "kill", *SHORT, f"optimizer={optimizer}", f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert out.returncode == -signal.SIGKILL
    record = read_record(run_dir)
    assert running(record)["generator"] == optimizer.capitalize()
    kept = completed(record)
    out = crash(EVALUATE, 3, "kill", f"resume={run_dir}", cwd=tmp_path)  # trials 3 and 4, killed in 5
    assert out.returncode == -signal.SIGKILL
    assert [t["status"] for t in read_record(run_dir)["trials"]] == [
        "completed",
        "abandoned",
        *["completed"] * 2,
        "running",
    ]
    assert_resumed_to_the_full_budget(tmp_path, run_dir, kept, abandoned=2)
    record = read_record(run_dir)
    points = [t["params"] for t in completed(record)]
    assert len({tuple(p.items()) for p in points}) == len(points), points
    for interrupted in (t["params"] for t in record["trials"] if t["status"] == "abandoned"):  # tuned keys only
        assert sum(interrupted.items() <= p.items() for p in points) == 1, interrupted  # drawn again, once


def an_external_kill_seen_in_the_record_during_a_gp_trial(tmp_path):
    """As a user's power cut would: SIGKILL from outside once the record shows a GP trial running."""
    run_dir = tmp_path / "run"
    proc = start(tmp_path, *SHORT, "optimizer.repeats=2", "task.goal_distance_m=1.0", f"hydra.run.dir={run_dir}")
    record = wait_for_record(
        run_dir, proc, lambda r: any(t["status"] == "running" and t["generator"] == "GP" for t in r["trials"])
    )
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    record = read_record(run_dir)  # the trial may have finished between the look and the kill
    abandoned = sum(t["status"] == "running" for t in record["trials"])
    assert_resumed_to_the_full_budget(tmp_path, run_dir, completed(record), abandoned=abandoned)


def an_unexpected_error_is_one_line_keeps_the_record_and_resumes(tmp_path):
    run_dir = tmp_path / "run"
    out = crash(EVALUATE, 3, "raise", *SHORT, f"hydra.run.dir={run_dir}", cwd=tmp_path)  # inside trial 2
    assert out.returncode == 1
    assert "Traceback" not in out.stderr
    (line,) = [line for line in out.stderr.splitlines() if line.startswith("allibot: error:")]
    assert "trial 2" in line and "RuntimeError: injected fault" in line and f"{RESUME_HINT}{run_dir}" in line
    log = (run_dir / "allibot.log").read_text()
    assert "Traceback" in log and "injected fault" in log
    record = read_record(run_dir)
    assert record["status"] == "failed"
    assert [t["status"] for t in record["trials"]] == ["completed", "abandoned"]
    assert "injected fault" in record["trials"][1]["reason"]
    parents, children = mlflow_runs(tmp_path, record["mlflow_run_id"])
    assert parents[0].info.status == "FAILED" and all(c.info.status != "RUNNING" for c in children)
    assert_resumed_to_the_full_budget(tmp_path, run_dir, completed(record), abandoned=1)


def gp_kill_scenarios(acquisitions) -> dict:
    return {
        f"kill_and_ctrl_c_in_gp_trials[{acq}]": functools.partial(kill_then_ctrl_c_in_gp_trials, acquisition=acq)
        for acq in acquisitions
    }


SCENARIOS = {
    **gp_kill_scenarios(list(Acquisition)),
    "kills_in_a_gp_trial_and_the_confirmation[multi_objective]": (
        kills_in_a_gp_trial_and_the_confirmation_of_a_multi_objective_run
    ),
    "kills_at_baseline_seed_point_unclosed_child_confirmation_and_summary": (
        kills_at_the_baseline_a_seed_point_before_mlflow_closes_and_in_the_summary
    ),
    **{
        f"two_kills_in_trials[{name}]": functools.partial(
            comparison_strategy_resumes_after_two_kills, optimizer=name
        )
        for name in ("sobol", "random")
    },
    "external_kill_seen_in_the_record": an_external_kill_seen_in_the_record_during_a_gp_trial,
    "unexpected_error": an_unexpected_error_is_one_line_keeps_the_record_and_resumes,
}


def run_scenarios(tmp_path_factory, scenarios: dict) -> dict[str, BaseException | None]:
    """Every scenario, each a chain of real processes in its own folder, two at a time.

    Two chains keep both cores busy; the crash points are exact, so how fast the
    machine is changes when a chain ends, never how."""
    root = tmp_path_factory.mktemp("resume")
    folders = {name: root / re.sub(r"\W", "_", name) for name in scenarios}
    for folder in folders.values():
        folder.mkdir()
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(scenario, folders[name]) for name, scenario in scenarios.items()}
    return {name: future.exception() for name, future in futures.items()}


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory) -> dict[str, BaseException | None]:
    return run_scenarios(tmp_path_factory, SCENARIOS)


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_resume_reaches_the_budget_with_nothing_lost_or_repeated(outcomes, scenario):
    if outcomes[scenario] is not None:
        raise outcomes[scenario]
