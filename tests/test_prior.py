"""``optimizer.prior``: earlier runs' points as the GP's prior mean, trusted as far as this robot's points agree.

The synthetic cases run this project's generation strategy in a real Ax ``Client`` on a 2-D
speed bump (tests/synthetic_prior.py); the values they check are the bump's own.
"""

from __future__ import annotations

import pytest

from allibot.core.errors import ConfigError
from allibot.optim.priors import load_prior
from tests.allibot_cli import EVALUATE, TINY, allibot, assert_refused_in_one_line, crash, mlflow_runs, read_record
from tests.synthetic_prior import (
    BASELINE,
    SPACE,
    Loop,
    bump,
    distance,
    prior_points,
    write_evaluation,
    write_record,
)

ROBOT_PEAK = (0.8, 0.7)
ROBOT = bump(ROBOT_PEAK)
TARGET = 0.95 * ROBOT({"a": ROBOT_PEAK[0], "b": ROBOT_PEAK[1]})


def evaluations_to_target(loop: Loop, budget: int = 12) -> int:
    loop.attach(BASELINE, ROBOT(BASELINE))
    for k in range(1, budget + 1):
        if loop.step(ROBOT)[1] >= TARGET:
            return k
    return budget + 1


TRANSFERS = pytest.mark.parametrize("transfer", ["prior_mean", "mtgp"])


@TRANSFERS
def test_a_prior_that_matches_the_robot_finds_its_optimum_in_fewer_evaluations_than_none(tmp_path, transfer):
    prior = load_prior(str(write_record(tmp_path / "sim", prior_points(ROBOT))), "trot", SPACE)
    assert prior is not None and len(prior.y) == 32
    with_prior = Loop(prior, seed_points=1, transfer=transfer)
    informed = evaluations_to_target(with_prior)
    cold = evaluations_to_target(Loop(None, seed_points=3))
    assert distance(with_prior.points[1], ROBOT_PEAK) < 0.1  # the first GP trial goes where the prior says
    assert informed == 2 and with_prior.weight() > 0.5
    assert cold >= 4 and informed < cold


@TRANSFERS
def test_a_misleading_prior_is_set_aside_once_the_robot_contradicts_it(tmp_path, transfer):
    """The prior's peak is a corner where the robot is at its floor speed: once the robot has measured
    that, the GP gives the prior (almost) no weight. With the prior as the mean, its points then keep
    away from that corner. The multi-task GP's do not: its fourth GP point is 0.12 from that corner."""
    wrong_peak = (0.15, 0.85)
    prior = load_prior(str(write_record(tmp_path / "sim", prior_points(bump(wrong_peak)))), "trot", SPACE)
    loop = Loop(prior, seed_points=1, transfer=transfer)
    loop.attach(BASELINE, ROBOT(BASELINE))
    there = {"a": wrong_peak[0], "b": wrong_peak[1]}
    loop.attach(there, ROBOT(there))  # slow: 2.0 cm/s where the prior expects its best
    later = [loop.step(ROBOT)[0] for _ in range(5)]  # a Sobol point, then the GP
    assert abs(loop.weight()) < 0.3  # from 1 (its prior) to about nothing, or the cold GP chosen (0)
    if transfer == "prior_mean":
        assert all(distance(p, wrong_peak) > 0.3 for p in later[1:]), later


@TRANSFERS
def test_a_misleading_prior_costs_the_cold_start_at_most_two_evaluations(tmp_path, transfer):
    wrong = load_prior(str(write_record(tmp_path / "sim", prior_points(bump((0.15, 0.85))))), "trot", SPACE)
    misled = evaluations_to_target(Loop(wrong, seed_points=1, transfer=transfer))
    cold = evaluations_to_target(Loop(None, seed_points=3))
    assert misled <= cold + 2, (misled, cold)


def test_a_prior_from_a_list_pools_every_run(tmp_path):
    points = prior_points(ROBOT)
    first = write_record(tmp_path / "one", points[:10])
    second = write_record(tmp_path / "two", points[10:])
    prior = load_prior([str(first), str(second)], "trot", SPACE)
    assert [s.points for s in prior.sources] == [10, 22]
    assert prior.y == tuple(v for _, v in points)


def unusable(kind: str, folder):
    """A prior source of each kind that must be refused."""
    few = prior_points(ROBOT, 4)
    return {
        "missing": lambda: folder / "missing",
        "not-a-run-dir": lambda: folder,
        "other-gait": lambda: write_record(folder / "swim", few, gait="anguilliform"),
        "other-parameters": lambda: write_record(folder / "other", few, space={"a": [0.0, 1.0]}),
        "other-bounds": lambda: write_record(folder / "wider", few, space={"a": [0.0, 2.0], "b": [0.0, 1.0]}),
        "an-evaluation": lambda: write_evaluation(folder / "eval", BASELINE, 4.0),
    }[kind]()


@pytest.mark.parametrize(
    ("kind", "expected"),
    [
        ("missing", "no such run dir or MLflow run"),
        ("not-a-run-dir", "has no result.json"),
        ("other-gait", "tuned gait anguilliform; this run tunes trot"),
        ("other-parameters", "searched {a: [0, 1]}; this run searches {a: [0, 1], b: [0, 1]}"),
        ("other-bounds", "searched {a: [0, 2], b: [0, 1]}"),
        ("an-evaluation", "is a mode=evaluate record, not an optimization's"),
    ],
)
def test_a_prior_that_cannot_be_used_is_refused_naming_the_key(tmp_path, kind, expected):
    source = unusable(kind, tmp_path)
    with pytest.raises(ConfigError) as refused:
        load_prior(str(source), "trot", SPACE)
    message = str(refused.value)
    assert message.startswith("optimizer.prior: ") and expected in message and "\n" not in message


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("optimizer.prior=no/such/run", "optimizer.prior"),
        ("optimizer.prior=0123456789abcdef0123456789abcdef", "optimizer.prior"),  # an MLflow id not in the store
        ("optimizer.prior=x optimizer.strategy=sobol", "optimizer.prior"),
        ("optimizer.prior=x optimizer.prior_seed_points=-1", "optimizer.prior_seed_points"),
        ("optimizer.prior=x optimizer.transfer=mtgp optimizer.noise=measured", "optimizer.transfer"),
        ("optimizer.prior=x optimizer.transfer=both", "optimizer.transfer"),
    ],
)
def test_bad_prior_input_is_one_line_before_anything_starts(tmp_path, override, key):
    assert_refused_in_one_line(tmp_path, override, key)


def test_a_prior_of_another_search_space_is_refused_on_the_command_line(tmp_path):
    record = write_record(tmp_path / "other", prior_points(ROBOT, 4))  # a, b: not the trot's A_K, A_B, T
    assert_refused_in_one_line(tmp_path, f"optimizer.prior={record}", "optimizer.prior")


def test_an_optimization_with_a_prior_names_it_links_it_and_resumes_with_it(tmp_path):
    """End to end on MuJoCo: a short optimization is the prior of the next; killed mid-run, it resumes."""
    prior_dir, run_dir = tmp_path / "sim", tmp_path / "robot"
    out = allibot(*TINY, f"hydra.run.dir={prior_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    earlier = read_record(prior_dir)
    measured = 1 + sum(t["status"] == "completed" for t in earlier["trials"]) + 1  # baseline, trials, confirmation
    args = [*TINY, "optimizer.max_evaluations=3", f"optimizer.prior={prior_dir.relative_to(tmp_path)}"]
    out = crash(EVALUATE, 3, "kill", *args, f"hydra.run.dir={run_dir}", cwd=tmp_path)  # baseline, trial 1, then 2
    assert out.returncode != 0
    out = allibot(f"resume={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    record = read_record(run_dir)
    prior = record["prior"]
    (source,) = prior["sources"]
    assert source["run_dir"] == str(prior_dir.resolve()) and source["mlflow_run_id"] == earlier["mlflow_run_id"]
    assert source["points"] == prior["points"] == measured
    gp_trials = [t for t in record["trials"] if t["status"] == "completed"]  # and the Sobol point
    assert [t["generator"] for t in gp_trials] == ["Sobol", "GP", "GP"]  # optimizer.prior_seed_points=1
    chosen_by_gp = {str(t["index"]) for t in record["trials"] if t["generator"] == "GP"}  # the abandoned one too
    assert set(prior["weights"]) == chosen_by_gp and len(chosen_by_gp) == 3
    assert prior["weight"] == prior["weights"][str(gp_trials[-1]["index"])]
    assert "prior: 1 run(s) (mujoco rough +0)" in out.stdout + out.stderr
    parents, _ = mlflow_runs(tmp_path, record["mlflow_run_id"])
    (parent,) = [p for p in parents if p.info.run_id == record["mlflow_run_id"]]
    assert parent.data.tags["prior_runs"] == earlier["mlflow_run_id"]
    assert parent.data.metrics["prior_weight"] == pytest.approx(prior["weight"])


def test_a_prior_is_found_by_its_mlflow_run_id(tmp_path):
    prior_dir = tmp_path / "sim"
    assert allibot(*TINY, f"hydra.run.dir={prior_dir}", cwd=tmp_path).returncode == 0
    run_id = read_record(prior_dir)["mlflow_run_id"]
    out = allibot(
        *TINY, "optimizer.max_evaluations=1", f"optimizer.prior={run_id}", "hydra.run.dir=next", cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr
    (source,) = read_record(tmp_path / "next")["prior"]["sources"]
    assert source["mlflow_run_id"] == run_id and source["run_dir"] == str(prior_dir.resolve())
