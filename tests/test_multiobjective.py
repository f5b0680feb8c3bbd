"""Speed and cost of transport together: a real MuJoCo run yields a Pareto front that is on the record,
beside convergence.png and in MLflow, and that no measured point beats; bad keys are refused in one line.

(A kill -9 resume of a two-objective run is in the kill-point matrix, tests/test_resume.py.)
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from allibot.record.results import load_result, save_result
from tests.allibot_cli import MULTI_OBJECTIVE, allibot, assert_refused_in_one_line, mlflow_runs, read_record

K_E, MIN_SPEED, MAX_COST = 6, 3.0, 15.0  # the baseline trot: 4.7 cm/s at a cost of transport of 9.9
# K_D: the means noise-free, as the simulator's nearly are. The GP then passes through every measured
# point, so the model's front at the sampled points is the measured one and the test can check it
# from the record alone; with a fitted noise level the GP smooths neighbours into each other.
SHORT = [
    "optimizer.deterministic=true",
    f"optimizer.max_evaluations={K_E}",
    "optimizer.seed_points=3",
    "optimizer.repeats=1",
    "optimizer.confirm_repeats=1",
    "task.goal_distance_m=0.3",
]


def dominates(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """(speed, cost of transport): ``a`` is at least as fast and as cheap as ``b``, and better on one."""
    return a[0] >= b[0] and a[1] <= b[1] and a != b


def measured(point: dict) -> tuple[float, float]:
    return point["mean_speed_cm_s"], point["mean_cost_of_transport"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("moo")
    run_dir = folder / "run"
    bounds = [f"optimizer.min_speed_cm_s={MIN_SPEED}", f"optimizer.max_cost_of_transport={MAX_COST}"]
    out = allibot(*MULTI_OBJECTIVE, *SHORT, *bounds, f"hydra.run.dir={run_dir}", cwd=folder)
    return folder, run_dir, out


def test_the_front_is_what_no_measured_point_beats_and_it_dominates_the_baseline(run):
    _, run_dir, out = run
    assert out.returncode == 0, out.stderr
    record = read_record(run_dir)
    assert record["status"] == "completed"
    points = [record["baseline"], *[t for t in record["trials"] if t["status"] == "completed"]]
    assert len(points) == K_E + 1 and all(p["mean_cost_of_transport"] is not None for p in points)
    by_index = {0: record["baseline"], **{t["index"]: t for t in record["trials"]}}
    front = record["pareto_front"]["points"]
    assert front, "an empty front"
    for point in front:  # each is a sampled point, its measurement the record's
        assert measured(point) == measured(by_index[point["index"]])
        assert {k: by_index[point["index"]]["params"][k] for k in point["params"]} == point["params"]
    # Non-dominated, checked from the trials' own means: no measured point beats a front point on both.
    for point in front:
        beaten_by = [p.get("index", 0) for p in points if dominates(measured(p), measured(point))]
        assert not beaten_by, (point["index"], beaten_by)
    predicted = [(p["predicted_speed_cm_s"], p["predicted_cost_of_transport"]) for p in front]
    assert not any(dominates(a, b) for a in predicted for b in predicted)
    assert [s for s, _ in predicted] == sorted((s for s, _ in predicted), reverse=True)  # fastest first
    baseline = measured(record["baseline"])
    assert any(p["index"] == 0 or dominates(measured(p), baseline) for p in front)
    # Within the bounds Ax was given, which the record keeps.
    assert record["pareto_front"]["min_speed_cm_s"] == MIN_SPEED
    assert record["pareto_front"]["max_cost_of_transport"] == MAX_COST
    assert all(s >= MIN_SPEED and c <= MAX_COST for s, c in predicted)
    thresholds = json.dumps(json.loads((run_dir / "ax_experiment.json").read_text())["experiment"])
    assert '"objective_thresholds"' in thresholds and f'"bound": {MIN_SPEED}' in thresholds
    # Two objectives: no single model's best; the front's fastest point is confirmed.
    assert record["best_model"] is None
    confirmation = record["confirmation"]
    assert confirmation["source"] == "front" and confirmation["status"] == "completed"
    assert {k: confirmation["params"][k] for k in front[0]["params"]} == front[0]["params"]
    # The plot beside convergence.png, the front's extent in the summary line, a record that loads.
    assert (run_dir / "pareto.png").stat().st_size > 0 and (run_dir / "convergence.png").exists()
    speeds = [s for s, _ in predicted]
    assert f"front of {len(front)} point(s): {min(speeds):.2f}-{max(speeds):.2f} cm/s" in out.stderr
    assert len(load_result(run_dir / "result.json").pareto_front.points) == len(front)


def test_mlflow_has_the_front_and_the_energy_of_the_baseline_and_the_best(run):
    folder, run_dir, out = run
    assert out.returncode == 0, out.stderr
    record = read_record(run_dir)
    front = record["pareto_front"]["points"]
    (parent,), _ = mlflow_runs(folder, record["mlflow_run_id"])
    metrics, tags = parent.data.metrics, parent.data.tags
    assert tags["objectives"] == "speed,cost_of_transport" and tags["acquisition"] == "qlognehvi"
    assert metrics["front_points"] == len(front)
    assert metrics["front_max_speed_cm_s"] == pytest.approx(max(p["predicted_speed_cm_s"] for p in front))
    assert metrics["front_min_cost_of_transport"] == pytest.approx(
        min(p["predicted_cost_of_transport"] for p in front)
    )
    assert metrics["baseline_cost_of_transport"] == pytest.approx(record["baseline"]["mean_cost_of_transport"])
    best = next(t for t in record["trials"] if t["index"] == record["best"]["index"])
    assert metrics["best_cost_of_transport"] == pytest.approx(best["mean_cost_of_transport"])
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{folder / 'outputs' / 'mlflow.db'}")
    history = client.get_metric_history(parent.info.run_id, "front_speed_cm_s")
    assert [m.value for m in sorted(history, key=lambda m: m.step)] == pytest.approx(
        [p["predicted_speed_cm_s"] for p in front]
    )
    assert "pareto.png" in {a.path for a in client.list_artifacts(parent.info.run_id)}


MOO = " ".join(MULTI_OBJECTIVE)


@pytest.mark.parametrize(
    "override, key",
    [
        ("optimizer.objectives=[speed,energy]", "optimizer.objectives"),
        ("optimizer.objectives=[cost_of_transport]", "optimizer.objectives"),
        ("optimizer.objectives=[speed,speed]", "optimizer.objectives"),
        ("optimizer.objectives=[cost_of_transport,speed]", "optimizer.objectives"),  # one spelling, as documented
        ("optimizer.min_speed_cm_s=3", "optimizer.min_speed_cm_s"),  # a bound of the front, with one objective
        (f"{MOO} optimizer.min_speed_cm_s=3", "optimizer.min_speed_cm_s"),  # Ax needs both bounds
        (f"{MOO} optimizer.max_cost_of_transport=12", "optimizer.max_cost_of_transport"),
        (f"{MOO} optimizer.min_speed_cm_s=-1 optimizer.max_cost_of_transport=12", "optimizer.min_speed_cm_s"),
        (f"{MOO} optimizer.min_speed_cm_s=3 optimizer.max_cost_of_transport=0", "optimizer.max_cost_of_transport"),
        (f"{MOO} optimizer.min_speed_cm_s=fast", "optimizer.min_speed_cm_s"),
        (f"{MOO} optimizer.acquisition=ucb", "optimizer.acquisition"),
        (f"{MOO} optimizer=sobol", "optimizer.strategy"),
    ],
)
def test_bad_multi_objective_input_is_one_line_naming_the_key(tmp_path, override, key):
    assert_refused_in_one_line(tmp_path, override, key)


def test_a_record_of_an_earlier_version_loads_without_a_front_and_a_front_round_trips(tmp_path, run):
    older = Path(__file__).with_name("fixtures") / "f6b5592" / "optimize_result.json"  # before energy, too
    assert load_result(older).pareto_front is None
    _, run_dir, _ = run
    result = load_result(run_dir / "result.json")
    save_result(tmp_path / "result.json", result)
    assert load_result(tmp_path / "result.json") == result and result.pareto_front.points
