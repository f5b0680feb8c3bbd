"""One model across slopes (``optimizer.context=slope``): the GP over (gait, slope) learns where the best
gait moves with the slope; a real run puts every trial on its schedule's slope, on the record, through a
``kill -9``; it recommends and confirms a gait per slope, and ``mode=evaluate`` asks it for any slope.
"""

from __future__ import annotations

import io

import pytest
import torch

from allibot.cli.evaluate import run_evaluate
from allibot.config import compose_config
from allibot.config.compose import typed
from allibot.config.validate import validate
from allibot.core.errors import ConfigError
from allibot.core.progress import Progress
from allibot.env.experiment import Experiment
from allibot.optim.ax_loop import AxLoop
from allibot.optim.context import context_schedule, slope_for
from allibot.optim.ei_plus import at_fixed_features, best_observed_at
from allibot.optim.run import run_optimize
from allibot.record.results import (
    Baseline,
    ContextRecommendation,
    ContextResult,
    Header,
    OptimizationResult,
    PointSummary,
    Trial,
    TrialStatus,
    load_result,
    save_result,
)
from tests.allibot_cli import (
    EVALUATE,
    allibot,
    assert_refused_in_one_line,
    crash,
    mlflow_runs,
    read_record,
)
from tests.synthetic_prior import write_record
from tests.synthetic_slope import SPACE, best_knee, measured, speed

SCHEDULE = (-3.0, 3.0)
K_E = 4
CONTEXT = [
    "optimizer.context=slope",
    f"optimizer.context_schedule=[{','.join(f'{s:g}' for s in SCHEDULE)}]",
    f"optimizer.max_evaluations={K_E}",
    "optimizer.seed_points=2",
    "optimizer.repeats=1",
    "optimizer.confirm_repeats=1",
    "optimizer.workers=1",
    "task.goal_distance_m=0.3",
]


def test_one_gp_over_gait_and_slope_recommends_the_gait_each_slope_needs(compose):
    """The real generation strategy (Sobol, then EI-plus) on a landscape whose best A_K moves 11 deg
    from -5 to +5: the recommendations follow it, also at a slope never run (2.5)."""
    cfg = compose(
        "optimizer.context=slope",
        "optimizer.context_schedule=[-5,0,5]",
        "optimizer.deterministic=true",
        "optimizer.max_evaluations=18",
        "optimizer.seed_points=4",
    )
    loop = AxLoop.of(cfg)
    record = OptimizationResult(Header("optimize", "mujoco", "rough", 0.0, "trot", 0))
    baseline = measured({"A_K": 20.0, "A_B": 20.0, "T": 4.5}, 0.0)
    loop.attach_baseline(baseline)
    record.baseline = Baseline(measurement=baseline)
    schedule = context_schedule(cfg.optimizer)
    for n in range(1, 19):
        slope = slope_for(schedule, n)
        index, tuned, node = loop.next_trial(slope)
        point = measured(tuned, slope)
        loop.tell(index, point, node, slope)
        record.trials.append(
            Trial(measurement=point, index=index, status="completed", generator=node, slope_deg=slope)
        )
    # Ax ran every trial at its schedule's slope (the optimizer observes it, never chooses it).
    ran_at = loop.client.summarize().set_index("trial_index")["slope_deg"]
    assert [ran_at[t.index] for t in record.trials] == [slope_for(schedule, n) for n in range(1, 19)]
    slopes = [-5.0, 0.0, 2.5, 5.0]
    recommended = loop.recommend(slopes, record)
    for slope, (tuned, predicted, _) in zip(slopes, recommended, strict=True):
        best = speed({"A_K": best_knee(slope), "A_B": 25.0, "T": 4.0}, slope)
        assert abs(tuned["A_K"] - best_knee(slope)) < 1.5, (slope, tuned)
        assert speed(tuned, slope) >= 0.97 * best, (slope, tuned)
        assert all(SPACE[n][0] <= v <= SPACE[n][1] for n, v in tuned.items())
        assert predicted == pytest.approx(speed(tuned, slope), abs=0.5)  # the model's mean, near the truth
    knees = [tuned["A_K"] for tuned, _, _ in recommended]
    assert knees == sorted(knees) and knees[-1] - knees[0] > 8.0  # one gait for all slopes would fail here


def test_the_incumbent_is_taken_at_the_trials_slope():
    sampled = torch.tensor([[20.0, 25.0, 4.0, -5.0], [25.0, 20.0, 3.5, 5.0]], dtype=torch.double)
    moved = at_fixed_features(sampled, {3: 2.0})
    assert moved[:, 3].tolist() == [2.0, 2.0] and torch.equal(moved[:, :3], sampled[:, :3])
    assert sampled[:, 3].tolist() == [-5.0, 5.0]  # the model's own training inputs are untouched
    assert at_fixed_features(sampled, None) is sampled  # without a context: as before


def test_the_observed_incumbent_is_the_fastest_point_measured_at_the_trials_slope():
    sampled = torch.tensor([[20.0, -5.0], [25.0, 5.0], [30.0, -5.0]], dtype=torch.double)
    speeds = torch.tensor([[1.5], [9.0], [-2.0]], dtype=torch.double)  # standardized: below zero too
    assert best_observed_at(sampled, speeds, {1: -5.0}) == 1.5  # the 9.0 is another slope's
    assert best_observed_at(sampled, speeds, {1: 5.0}) == 9.0
    assert best_observed_at(sampled, speeds - 5.0, {1: -5.0}) == -3.5  # the best is below zero
    assert best_observed_at(sampled, speeds, {1: 0.0}) is None  # no gait measured at this slope yet


def test_a_contextual_record_round_trips_and_a_plain_one_has_no_context_keys(tmp_path):
    header = Header("optimize", "mujoco", "rough", 0.0, "trot", 0)

    def point() -> PointSummary:
        return PointSummary(params={"A_K": 20.0})

    plain = OptimizationResult(header, trials=[Trial(measurement=point(), index=1, status=TrialStatus.COMPLETED)])
    save_result(tmp_path / "plain.json", plain)
    text = (tmp_path / "plain.json").read_text()
    assert '"context"' not in text and text.count('"slope_deg"') == 1  # the header's alone
    contextual = OptimizationResult(
        header,
        trials=[Trial(measurement=point(), index=1, status=TrialStatus.COMPLETED, slope_deg=-2.0)],
        context=ContextResult(
            "slope", [-5.0, 5.0], [-2.0, 2.0], [ContextRecommendation(2.0, {"A_K": 21.0}, 6.0, 0.1)]
        ),
    )
    save_result(tmp_path / "context.json", contextual)
    assert load_result(tmp_path / "context.json") == contextual
    # Best so far, like best, among the trials at the header's slope (0): a descent's speed is not one.
    contextual.trials += [
        Trial(
            measurement=PointSummary(params={"A_K": 25.0}, mean_speed_cm_s=v),
            index=2,
            status=TrialStatus.COMPLETED,
            slope_deg=s,
        )
        for v, s in ((9.0, -2.0), (7.0, 0.0), (8.0, 2.0))
    ]
    contextual.trials[0].measurement.mean_speed_cm_s = 10.0
    assert contextual.best_so_far() == [None, None, 7.0, 7.0]
    assert load_result(tmp_path / "plain.json") == plain


@pytest.fixture(scope="module")
def contextual_run(tmp_path_factory):
    """A contextual MuJoCo run, as the command line runs one (in this process: no second start-up),
    its terminal lines captured."""
    folder = tmp_path_factory.mktemp("context")
    run_dir = folder / "run"
    cfg = compose_config([*CONTEXT, f"tracking.uri=sqlite:///{folder / 'outputs' / 'mlflow.db'}"])
    validate(cfg)
    terminal = io.StringIO()
    run_optimize(typed(cfg), run_dir, progress=Progress(terminal))
    return folder, run_dir, read_record(run_dir), terminal.getvalue()


def test_every_trial_runs_on_its_schedules_slope(contextual_run, compose):
    folder, _, record, _ = contextual_run
    trials = record["trials"]
    assert [(t["status"], t["slope_deg"]) for t in trials] == [("completed", s) for s in SCHEDULE * 2]
    assert record["context"]["schedule"] == list(SCHEDULE) and record["context"]["range"] == [-5.0, 5.0]
    # Each trial's run is the one an engine built at that slope gives (same seed, same point): the slope
    # was the floor's, not a label.
    for slope in SCHEDULE:
        experiment = Experiment.of(compose(*CONTEXT, f"slope={slope:g}"))
        try:
            for trial in (t for t in trials if t["slope_deg"] == slope):
                again = experiment.evaluate_point(trial["params"], 1, point=trial["index"])
                assert again.speeds_cm_s == trial["speeds_cm_s"]
        finally:
            experiment.close()
    # best and the improvement factor compare the baseline's slope (0) with itself: no trial ran there.
    assert record["best"] is None and record["improvement_factor"] is None
    _, children = mlflow_runs(folder, record["mlflow_run_id"])
    tagged = {c.data.tags["trial"]: c.data.tags.get("slope_deg") for c in children}
    assert {str(t["index"]): f"{t['slope_deg']:g}" for t in trials}.items() <= tagged.items()


def test_a_gait_is_recommended_and_confirmed_per_slope_on_record_mlflow_and_terminal(contextual_run):
    folder, _, record, output = contextual_run
    recommendations = record["context"]["recommendations"]
    assert [r["slope_deg"] for r in recommendations] == sorted(SCHEDULE)
    assert record["best_model"] is None and record["confirmation"] is None  # one per slope instead
    (parent,), children = mlflow_runs(folder, record["mlflow_run_id"])
    metrics = parent.data.metrics
    assert parent.data.tags["context"] == "slope"
    for r in recommendations:
        assert set(r["params"]) == {"A_K", "A_B", "T"}
        confirmation = r["confirmation"]
        assert confirmation["status"] == "completed" and confirmation["source"] == "context"
        assert {k: confirmation["params"][k] for k in r["params"]} == r["params"]
        slope = f"{r['slope_deg']:g}"
        assert metrics[f"slope_{slope}/confirmed_speed_cm_s"] == confirmation["mean_speed_cm_s"]
        assert metrics[f"slope_{slope}/A_K"] == r["params"]["A_K"]
        line = f"slope {r['slope_deg']:+g} deg: "
        assert line in output and f"confirmed {confirmation['mean_speed_cm_s']:.2f} cm/s" in output
    names = {c.info.run_name.split(" · ")[0] for c in children}
    assert {f"confirmation {s:+g} deg" for s in SCHEDULE} <= names


def test_evaluate_asks_the_finished_run_for_any_slope_in_range(contextual_run, compose, tmp_path):
    _, run_dir, record, _ = contextual_run
    cfg = compose_config(["mode=evaluate", f"evaluate.from_run={run_dir}", "slope=1.5", "optimizer.repeats=1"])
    validate(cfg)
    evaluation = run_evaluate(typed(cfg), tmp_path)
    assert evaluation.recommended_by.from_run == str(run_dir) and evaluation.header.slope_deg == 1.5
    assert evaluation.recommended_by.predicted_speed_cm_s is not None
    measured = evaluation.measurement
    tuned = {n: measured.params[n] for n in SPACE}
    assert all(SPACE[n][0] <= v <= SPACE[n][1] for n, v in tuned.items())
    assert load_result(tmp_path / "result.json") == evaluation
    # It ran at 1.5 deg on the run's own course: what an engine there gives, with evaluate's seeds.
    experiment = Experiment.of(compose(*CONTEXT, "slope=1.5"))
    try:
        assert experiment.evaluate_point(measured.params, 1, point=0).speeds_cm_s == measured.speeds_cm_s
    finally:
        experiment.close()
    # At a slope the run recommended for, the record's recommendation is run.
    at_three = run_evaluate(
        compose("mode=evaluate", f"evaluate.from_run={run_dir}", "slope=3", "optimizer.repeats=1"), tmp_path
    )
    (recorded,) = [r for r in record["context"]["recommendations"] if r["slope_deg"] == 3.0]
    assert {n: at_three.measurement.params[n] for n in SPACE} == recorded["params"]
    assert at_three.recommended_by.predicted_speed_cm_s == recorded["predicted_speed_cm_s"]


def test_a_killed_contextual_run_resumes_with_every_trials_slope(tmp_path):
    """SIGKILL in the second trial, then resume: nothing lost, the replacement at the slope it was to run."""
    run_dir = tmp_path / "run"
    killed = crash(EVALUATE, 3, "kill", *CONTEXT, f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert killed.returncode == -9, killed.stderr
    at_kill = read_record(run_dir)
    assert [(t["status"], t["slope_deg"]) for t in at_kill["trials"]] == [("completed", -3.0), ("running", 3.0)]
    out = allibot(f"resume={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    record = read_record(run_dir)
    assert [(t["status"], t["slope_deg"]) for t in record["trials"]] == [
        ("completed", -3.0),
        ("abandoned", 3.0),
        ("completed", 3.0),  # the replacement, where the interrupted one was to run
        ("completed", -3.0),
        ("completed", 3.0),
    ]
    assert record["trials"][0] == at_kill["trials"][0]  # kept as it was
    assert [r["confirmation"]["status"] for r in record["context"]["recommendations"]] == ["completed"] * 2


def test_a_contextual_run_killed_in_its_confirmations_keeps_the_first_and_runs_the_second_again(tmp_path):
    """Calls: 1 the baseline, 2-5 the trials, 6 and 7 the two slopes' confirmations; killed at 7."""
    run_dir = tmp_path / "run"
    killed = crash(EVALUATE, K_E + 3, "kill", *CONTEXT, f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert killed.returncode == -9, killed.stderr
    at_kill = read_record(run_dir)["context"]["recommendations"]
    assert [r["confirmation"]["status"] for r in at_kill] == ["completed", "running"]
    out = allibot(f"resume={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    record = read_record(run_dir)
    after = record["context"]["recommendations"]
    assert after[0] == at_kill[0]  # recommended and confirmed once
    assert {k: after[1][k] for k in ("slope_deg", "params")} == {k: at_kill[1][k] for k in ("slope_deg", "params")}
    assert after[1]["confirmation"]["status"] == "completed"
    _, children = mlflow_runs(tmp_path, record["mlflow_run_id"])
    second = [c for c in children if c.info.run_name.startswith(f"confirmation {after[1]['slope_deg']:+g} deg")]
    assert sorted(c.info.status for c in second) == ["FINISHED", "KILLED"]


def test_a_non_contextual_run_or_an_unknown_context_is_refused_in_one_line(tmp_path):
    assert_refused_in_one_line(tmp_path, "optimizer.context=terrain", "optimizer.context")
    plain = write_record(tmp_path / "plain", [({"A_K": 20.0}, 4.0), ({"A_K": 25.0}, 5.0)])
    assert_refused_in_one_line(tmp_path, f"mode=evaluate evaluate.from_run={plain} slope=2", "evaluate.from_run")


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        (["optimizer.objectives=[speed,cost_of_transport]"], "optimizer.objectives"),
        (["optimizer.prior=some/run"], "optimizer.prior"),
        (["optimizer=sobol"], "optimizer.strategy"),
        (["slope=7"], "slope"),
        (["optimizer.context_range=[-5,20]"], "optimizer.context_range"),
        (["optimizer.context_schedule=[0,6]"], "optimizer.context_schedule"),
        (["terrain=water", "gait=anguilliform"], "optimizer.context"),
    ],
)
def test_what_a_context_cannot_do_is_refused_naming_the_key(overrides, key):
    with pytest.raises(ConfigError) as refused:
        validate(compose_config(["optimizer.context=slope", *overrides]))
    message = str(refused.value)
    assert message.startswith(f"{key}: ") and "\n" not in message, message
    assert "allowed" in message or "not with optimizer.context=slope" in message, message
