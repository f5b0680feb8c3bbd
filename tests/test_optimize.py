"""The optimization as a user runs it: budget, record, MLflow layout, resume after SIGKILL, Ctrl-C, sweeps."""

from __future__ import annotations

import pytest

from tests.allibot_cli import HEADER_KEYS, allibot, assert_refused_in_one_line, mlflow_runs, run_record, succeed

FAST = ["optimizer.repeats=1", "task.timeout_s=60"]


def test_optimization_records_every_trial_once_in_result_and_mlflow(tmp_path):
    run_dir = tmp_path / "run"
    result = run_record(run_dir, "optimizer.max_evaluations=6", "optimizer.repeats=2", cwd=tmp_path)
    for key in (
        *HEADER_KEYS,
        "baseline",
        "best",
        "improvement_factor",
        "trials",
        "mlflow_run_id",
    ):
        assert key in result, key
    trials = result["trials"]
    assert len(trials) == 6 and all(t["status"] == "completed" for t in trials)
    assert len({t["index"] for t in trials}) == 6
    for t in trials:
        assert set(t) >= {"index", "params", "speeds_cm_s", "mean_speed_cm_s", "status", "reason"}
        assert len(t["speeds_cm_s"]) == 2
        assert t["seconds"] > 0  # the trial's cost, what ei_per_second_plus divides by
    assert [t["generator"] for t in trials] == ["Sobol"] * 3 + ["GP"] * 3
    # A trial at a point already measured (each tuned value within a thousandth of its range) says which.
    ranges = {n: high - low for n, (low, high) in result["search_space"].items()}
    points = [(0, result["baseline"]["params"])] + [(t["index"], t["params"]) for t in trials]
    for k, t in enumerate(trials, start=1):
        same = [i for i, p in points[:k] if all(abs(p[n] - t["params"][n]) <= 1e-3 * r for n, r in ranges.items())]
        assert t.get("repeat_of") == (same[0] if same else None), t
    assert set(result["baseline"]) >= {"params", "speeds_cm_s", "speed_cm_s"}
    best = max(t["mean_speed_cm_s"] for t in trials)
    assert result["best"]["speed_cm_s"] == best and set(result["best"]) >= {"params", "speed_cm_s", "sem_cm_s"}
    assert result["improvement_factor"] == pytest.approx(best / result["baseline"]["speed_cm_s"])
    assert best > result["baseline"]["speed_cm_s"]
    assert result["best"]["reached"] == result["best"]["runs"] == 2  # every run of the best reached the goal
    # The model's pick among the sampled points, then 3 fresh runs there (the default confirm_repeats).
    model = result["best_model"]
    assert model["index"] in {t["index"] for t in trials} | {0} and set(model["params"]) == {"A_K", "A_B", "T"}
    confirmation = result["confirmation"]
    assert confirmation["status"] == "completed" and len(confirmation["speeds_cm_s"]) == 3
    assert {k: confirmation["params"][k] for k in model["params"]} == model["params"]
    parents, children = mlflow_runs(tmp_path)
    assert len(parents) == 1 and parents[0].info.run_id == result["mlflow_run_id"]
    assert parents[0].data.metrics["improvement_factor"] == pytest.approx(result["improvement_factor"])
    assert parents[0].data.metrics["confirmed_speed_cm_s"] == pytest.approx(confirmation["mean_speed_cm_s"])
    names = ["baseline", "confirmation"] + [f"trial-{i:03d}" for i in range(1, 7)]
    assert sorted(c.info.run_name.split(" · ")[0] for c in children) == names
    # Each child is named with its measured speed: the runs table shows no metric by default.
    assert all(c.info.run_name.endswith(f" · {c.data.metrics['mean_speed_cm_s']:.2f} cm/s") for c in children)
    assert all(c.info.status == "FINISHED" for c in children)
    assert {"A_K", "A_B", "T", "A_H"} <= set(children[0].data.params)
    seconds = {t["mlflow_run_id"]: t["seconds"] for t in trials}
    for child in children:
        if child.info.run_id in seconds:
            assert child.data.metrics["seconds"] == pytest.approx(seconds[child.info.run_id])
    for name in ("result.json", "convergence.png", "best_trajectory.png", "ax_experiment.json", "config.yaml"):
        assert (run_dir / name).exists(), name


def test_a_two_value_sweep_makes_two_optimizations_grouped_in_mlflow(tmp_path):
    succeed("-m", "optimizer.max_evaluations=3,4", *FAST, cwd=tmp_path)
    parents, _ = mlflow_runs(tmp_path)
    assert len(parents) == 2
    sweeps = {p.data.tags.get("sweep") for p in parents}
    assert len(sweeps) == 1 and None not in sweeps
    assert sorted(p.data.params["optimizer.max_evaluations"] for p in parents) == ["3", "4"]


@pytest.mark.parametrize("strategy", ["sobol", "random"])
def test_comparison_strategies_spend_the_same_budget(tmp_path, strategy):
    trials = run_record(
        tmp_path / "run", f"optimizer={strategy}", "optimizer.max_evaluations=3", *FAST, cwd=tmp_path
    )["trials"]
    assert len(trials) == 3 and {t["generator"] for t in trials} == {strategy.capitalize()}


def test_ei_per_second_plus_fits_its_timing_gp_on_every_measured_cost(tmp_path):
    run_dir = tmp_path / "run"
    result = run_record(
        run_dir,
        "optimizer.acquisition=ei_per_second_plus",
        "optimizer.max_evaluations=3",
        "optimizer.seed_points=1",
        "optimizer.confirm_repeats=0",
        *FAST,
        cwd=tmp_path,
    )
    assert [t["generator"] for t in result["trials"]] == ["Sobol", "GP", "GP"]
    assert all(point["seconds"] > 0 for point in [result["baseline"], *result["trials"]])
    log = (run_dir / "allibot.log").read_text()
    # The baseline and the Sobol point before the first GP trial, one more before the second.
    assert "timing GP fitted on 2 measured point(s)" in log and "fitted on 3 measured point(s)" in log


@pytest.mark.parametrize(
    "override, key",
    [
        ("optimizer.max_evaluations=0", "optimizer.max_evaluations"),
        ("optimizer.seed_points=5 optimizer.max_evaluations=4", "optimizer.seed_points"),
        ("~gait.search_space.A_K ~gait.search_space.A_B ~gait.search_space.T", "gait.search_space"),
        ("optimizer.acquisition=thompson", "optimizer.acquisition"),
        ("resume=/nonexistent/run", "resume"),
        ("tracking.uri=ftp://x/y", "tracking.uri"),
    ],
)
def test_bad_optimizer_input_is_one_line(tmp_path, override, key):
    assert_refused_in_one_line(tmp_path, override, key)


def test_a_tracking_server_that_does_not_answer_is_one_line(tmp_path):
    out = allibot("tracking.uri=http://127.0.0.1:9", *FAST, cwd=tmp_path)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1].startswith("allibot: error: tracking.uri: no MLflow server answers")
    assert "Traceback" not in out.stderr
