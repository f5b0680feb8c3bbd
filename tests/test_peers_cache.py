"""benchmarks/peers_cache.py: the peers race's keys, saved runs and fixed optimum (numpy and scipy: seconds)."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("peers_cache", HERE.parent / "benchmarks" / "peers_cache.py")
pc = sys.modules.setdefault("peers_cache", importlib.util.module_from_spec(_spec))  # dataclasses look it up
_spec.loader.exec_module(pc)

CONFIG = {
    "mode": "optimize",
    "seed": 3,
    "tracking": {"uri": "sqlite:////somewhere/outputs/mlflow.db"},
    "gait": {"params": {"A_K": 20.0}, "search_space": {"A_K": [15.0, 30.0]}},
    "backend": {"name": "mujoco", "timestep": 0.002},
    "optimizer": {"repeats": 3, "max_retries": 2, "acquisition": "ei_plus"},
}


def sha256_of(value: object) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def test_objective_key_is_the_objectives_config_and_fingerprint():
    fingerprint = [4.411416, 3.2, 6.5]
    expected = sha256_of(
        {
            "config": {
                "gait": CONFIG["gait"],
                "backend": CONFIG["backend"],
                "optimizer": {"max_retries": 2},
            },
            "fingerprint": fingerprint,
        }
    )
    assert pc.objective_key(CONFIG, fingerprint) == expected


def test_objective_key_moves_with_the_physics_not_with_the_launch_folder():
    key = pc.objective_key(CONFIG, [4.4, 3.2, 6.5])
    elsewhere = {**CONFIG, "seed": 7, "tracking": {"uri": "sqlite:////else/mlflow.db"}}
    other_settings = {**CONFIG, "optimizer": {**CONFIG["optimizer"], "acquisition": "nei", "repeats": 1}}
    assert pc.objective_key(elsewhere, [4.4, 3.2, 6.5]) == key
    assert pc.objective_key(other_settings, [4.4, 3.2, 6.5]) == key
    assert pc.objective_key(CONFIG, [4.4, 3.2, 6.500001]) != key  # the simulator changed
    finer = {**CONFIG, "backend": {"name": "mujoco", "timestep": 0.001}}
    assert pc.objective_key(finer, [4.4, 3.2, 6.5]) != key
    retries = {**CONFIG, "optimizer": {**CONFIG["optimizer"], "max_retries": 0}}
    assert pc.objective_key(retries, [4.4, 3.2, 6.5]) != key


def test_a_finished_run_is_read_back_and_only_under_its_own_key(tmp_path):
    store = pc.RunStore(tmp_path)
    key = {"task": "gait5d", "seed": 0, "evaluations": 15, "baseline_in_budget": True}
    run = {"true_value": 8.5, "observed": [{"point": {"A_K": 20.0}, "value": 4.4}]}
    path = store.put("gait5d/ei_plus-seed0", key, run)
    assert path.parent == tmp_path / "gait5d"
    assert path.name == f"ei_plus-seed0-{sha256_of(key)[:16]}.json"
    assert store.get("gait5d/ei_plus-seed0", dict(key)) == run
    assert store.get("gait5d/ei_plus-seed0", {**key, "seed": 1}) is None
    assert store.get("gait5d/ei_plus-seed0", {**key, "baseline_in_budget": False}) is None


def test_a_damaged_or_foreign_run_file_counts_as_missing(tmp_path):
    store = pc.RunStore(tmp_path)
    key = {"task": "thesis3d", "seed": 2}
    path = store.put("thesis3d/random-seed2", key, {"true_value": 1.0})
    path.write_text(path.read_text()[:20])  # cut short
    assert store.get("thesis3d/random-seed2", key) is None
    path.write_text(json.dumps({"key": {"task": "thesis3d", "seed": 3}, "run": {"true_value": 2.0}}))
    assert store.get("thesis3d/random-seed2", key) is None


CENTRE = np.array([0.31, 0.72, 0.55])


def bowl(calls: list[tuple[int, int]], stop_after: int | None = None):
    """10 at CENTRE, falling off quadratically; records (runs, point index) of every call."""

    def speed(u: np.ndarray, runs: int, index: int) -> float:
        if stop_after is not None and len(calls) == stop_after:
            raise KeyboardInterrupt
        calls.append((runs, index))
        return 10.0 - 10.0 * float(np.sum((u - CENTRE) ** 2))

    return speed


SETTINGS = pc.SearchSettings(points=16, starts=2, local=40, recheck=4)


def test_the_dense_search_finds_the_optimum_and_rechecks_it_with_fresh_runs(tmp_path):
    calls: list[tuple[int, int]] = []
    state = pc.dense_search(bowl(calls), 3, tmp_path / "optimum.json", SETTINGS, log=lambda line: None)
    best = state["optimum"]
    assert np.allclose(best["unit"], CENTRE, atol=0.02)
    assert best["value"] == pytest.approx(10.0 - 10.0 * np.sum((np.array(best["unit"]) - CENTRE) ** 2))
    sweep = [c for c in calls if c[1] >= pc.SWEEP_POINT and c[1] < pc.LOCAL_POINT]
    assert sweep == [(3, pc.SWEEP_POINT + i) for i in range(16)]
    assert calls[-2:] == [(4, pc.RECHECK_POINT)] * 2  # each search's best, the same fresh runs
    local = [c for c in calls if c[1] == pc.LOCAL_POINT]
    assert all(runs == 5 for runs, _ in local) and len(local) <= 2 * (40 + 3)
    assert len(calls) <= SETTINGS.runs(3)  # the bound the race prints (in runs; here in calls)
    assert pc.dense_search(bowl(calls), 3, tmp_path / "optimum.json", SETTINGS) == state  # cached


def test_a_stopped_dense_search_goes_on_where_it_stopped(tmp_path):
    whole: list[tuple[int, int]] = []
    expected = pc.dense_search(bowl(whole), 3, tmp_path / "whole.json", SETTINGS, log=lambda line: None)
    for stop in (5, 16 + 7, len(whole) - 1):  # in the sweep, in the first local search, at the recheck
        path, first, rest = tmp_path / f"stopped{stop}.json", [], []
        with pytest.raises(KeyboardInterrupt):
            pc.dense_search(bowl(first, stop_after=stop), 3, path, SETTINGS, log=lambda line: None)
        state = pc.dense_search(bowl(rest), 3, path, SETTINGS, log=lambda line: None)
        assert first + rest == whole  # nothing evaluated twice, nothing skipped
        assert state == expected


def test_other_search_settings_start_the_search_again(tmp_path):
    path = tmp_path / "optimum.json"
    pc.dense_search(bowl([]), 3, path, SETTINGS, log=lambda line: None)
    calls: list[tuple[int, int]] = []
    pc.dense_search(bowl(calls), 3, path, pc.SearchSettings(points=8, starts=1, local=10, recheck=2), log=print)
    assert calls[0] == (3, pc.SWEEP_POINT)


def load_bench():
    spec = importlib.util.spec_from_file_location("bench_peers", HERE.parent / "benchmarks" / "bench_peers.py")
    bench = sys.modules.setdefault("bench_peers", importlib.util.module_from_spec(spec))
    spec.loader.exec_module(bench)
    return bench


def test_the_race_saves_a_run_and_reads_it_back_with_the_baseline_first(tmp_path, monkeypatch):
    """bench_peers.race on hartmann3 (no simulation): random search, the baseline inside K_E = 5."""
    bench = load_bench()
    monkeypatch.setattr(bench, "RUNS", pc.RunStore(tmp_path))
    task, (method,) = bench.TASKS["hartmann3"], bench.available(["random"]).values()
    inside = bench.RaceProtocol(baseline_in_budget=True, runs=None)
    outcome = bench.race(task, method, inside, budget=5, seed=4, confirm=3)

    noise, points = np.random.default_rng(4), np.random.default_rng(4).random((4, 3))
    centre = {"x1": 0.5, "x2": 0.5, "x3": 0.5}
    expected = [(centre, bench.HARTMANN3(centre) + noise.normal(0.0, 0.1))]
    for u in points:
        point = dict(zip(("x1", "x2", "x3"), map(float, u), strict=True))
        expected.append((point, bench.HARTMANN3(point) + noise.normal(0.0, 0.1)))
    assert [o.point for o in outcome.observed] == [point for point, _ in expected]
    assert [o.value for o in outcome.observed] == pytest.approx([value for _, value in expected], abs=1e-12)
    best = max(expected, key=lambda e: e[1])[0]
    assert outcome.recommended == best and outcome.true_value == bench.HARTMANN3(best)
    assert outcome.suggestions == 4 and not outcome.cached

    (saved,) = tmp_path.glob("hartmann3/random-seed4-*.json")
    again = bench.race(task, method, inside, budget=5, seed=4, confirm=3)
    assert again.cached and again.observed == outcome.observed and again.true_value == outcome.true_value
    outside = bench.race(task, method, bench.RaceProtocol(False, None), budget=5, seed=4, confirm=3)
    assert not outside.cached and outside.observed[0].point != centre  # another protocol, another run
    assert len(list(tmp_path.glob("hartmann3/*.json"))) == 2 and saved.exists()


@pytest.mark.parametrize("dims", [3, 6])
def test_the_hartmann_tasks_are_botorchs_hartmann_functions_negated(dims):
    """Checked against BoTorch's own Hartmann (a minimisation, so negated) at random points and its optimiser."""
    import torch
    from botorch.test_functions.synthetic import Hartmann

    bench = load_bench()
    task, reference = bench.TASKS[f"hartmann{dims}"], Hartmann(dim=dims)
    units = np.vstack([np.random.default_rng(0).random((20, dims)), np.array(reference._optimizers)])
    ours = [task.function(point) for point in bench.scaled(units, task.bounds())]
    theirs = -reference.evaluate_true(torch.tensor(units)).numpy()
    assert ours == pytest.approx(theirs.tolist(), rel=1e-6)  # its constants are float32
    assert task.function.maximum == pytest.approx(-reference.optimal_value, abs=1e-5)
    assert task.baseline() == dict.fromkeys(task.function.names, 0.5)
