"""The thesis's studies as presets, run in parallel (joblib) and on a local Ray instance, and reported."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from allibot.config.schema import seed_points_for
from allibot.report.study import load_from_mlflow
from allibot.report.study import main as report_main
from tests.allibot_cli import mlflow_runs, run_record, succeed

SMALL = ["optimizer.max_evaluations=2", "optimizer.seed_points=2", "optimizer.repeats=1", "task.timeout_s=60"]


def test_ke_study_pairs_each_budget_with_the_thesis_seed_points(compose):
    assert [seed_points_for(k) for k in (10, 15, 20, 30, 40, 50)] == [3, 3, 3, 3, 4, 5]
    cfg = compose("experiment=ke_study", "optimizer.max_evaluations=40")
    assert cfg.optimizer.seed_points == 4


def test_ke_study_records_the_resolved_seed_points(tmp_path):
    record = run_record(
        tmp_path / "run",
        "experiment=ke_study",
        "optimizer.max_evaluations=3",
        "optimizer.repeats=1",
        "task.timeout_s=60",
        cwd=tmp_path,
    )
    assert record["optimizer"]["seed_points"] == 3


# README.md's table of presets, one row per job of the sweep: (terrain, slope, gait, K_E, K_S) x seeds.
KE_DEFAULT = 15  # conf/optimizer: the budget every preset but ke_study keeps
PRESET_JOBS = {
    "slope_study": ({("rough", float(s), "trot", KE_DEFAULT, 3) for s in range(-5, 6)}, {0, 1}),
    "ke_study": (
        {("rough", 0.0, "trot", k, s) for k, s in zip((10, 20, 30, 40, 50), (3, 3, 3, 4, 5), strict=True)},
        {0, 1},
    ),
    "terrain_study": (
        {("slip", 0.0, "trot", KE_DEFAULT, 3), ("rough", 0.0, "trot", KE_DEFAULT, 3)}
        | {("rough", 5.0, "trot", KE_DEFAULT, 3), ("rough", -5.0, "trot", KE_DEFAULT, 3)},
        {0, 1},
    ),
    "swim_study": ({("water", 0.0, "anguilliform", KE_DEFAULT, 3)}, {0, 1, 2}),
}


def sweep_jobs(preset: str) -> list:
    """The typed config of each job the preset's sweep launches: the sweeper's params split as
    Hydra's basic sweeper splits them, each job composed as the launcher composes it."""
    from hydra import compose, initialize_config_dir
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from allibot.config.compose import CONF_DIR, typed
    from allibot.config.schema import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="allibot"):
        hydra_cfg = compose(config_name="config", overrides=[f"experiment={preset}"], return_hydra_config=True)
        params = [f"{key}={value}" for key, value in hydra_cfg.hydra.sweeper.params.items()]
        (batch,) = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(params), None)
        return [typed(compose(config_name="config", overrides=[f"experiment={preset}", *job])) for job in batch]


@pytest.mark.parametrize("preset", sorted(PRESET_JOBS))
def test_every_preset_composes_and_passes_the_checks(tmp_path, preset):
    succeed(f"experiment={preset}", "--cfg", "hydra", cwd=tmp_path)
    jobs = [
        (
            (c.terrain.name, float(c.slope), c.gait.name, c.optimizer.max_evaluations, c.optimizer.seed_points),
            c.seed,
        )
        for c in sweep_jobs(preset)
    ]
    cases, seeds = PRESET_JOBS[preset]
    assert sorted(jobs) == sorted((case, seed) for case in cases for seed in seeds)


def test_parallel_slope_study_keeps_every_run_and_the_report_shows_speed_falling(tmp_path):
    succeed(
        "-m",
        "experiment=slope_study",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "hydra.sweeper.params.slope='-5,5'",
        "hydra.sweeper.params.seed='0'",
        *SMALL,
        "optimizer.max_evaluations=3",
        cwd=tmp_path,
    )
    parents, children = mlflow_runs(tmp_path)
    assert len(parents) == 2 and len({p.data.tags["sweep"] for p in parents}) == 1
    assert (
        len(children) == 2 * 5
    )  # baseline, 3 trials and the confirmation each, none lost to "database is locked"
    assert all(c.info.status == "FINISHED" for c in children)
    sweep = Path(parents[0].data.tags["sweep"])
    report_main([str(sweep), "--tracking-uri", f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}"])
    page = (sweep / "report" / "report.md").read_text()
    section = page.split("## Speed against slope", 1)[1].split("\n## ", 1)[0]  # the gait table has slope rows too
    rows = [line for line in section.splitlines() if line.startswith("| -5 ") or line.startswith("| +5 ")]
    down, up = (float(row.split("|")[2].split()[0]) for row in rows)
    assert down > up
    for figure in ("speed_vs_slope.png", "best_so_far.png", "speed_per_terrain.png", "response_slices.png"):
        assert (sweep / "report" / figure).stat().st_size > 1000
    from_mlflow = load_from_mlflow("allibot", f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}", str(sweep))
    assert len(from_mlflow) == 2


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def ray_cluster(tmp_path):
    """A one-node Ray cluster on loopback, started and stopped by the test."""
    beside = Path(sys.executable).parent / "ray"  # pip's script dir, also where pyenv has no shim yet
    ray = str(beside) if beside.exists() else shutil.which("ray")
    if ray is None:
        pytest.fail("ray is not installed: pip install -e '.[dev]'")
    token = tmp_path / "ray_token"
    token.write_text(secrets.token_hex(32))
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0"}
    port = free_port()
    subprocess.run(
        [
            ray,
            "start",
            "--head",
            f"--port={port}",
            "--num-cpus=2",
            "--include-dashboard=false",
            "--node-ip-address=127.0.0.1",
            "--disable-usage-stats",
        ],
        env=env,
        check=True,
        capture_output=True,
        timeout=120,
    )
    try:
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([ray, "stop", "--force"], env=env, capture_output=True, timeout=120)


@pytest.mark.slow  # a local Ray instance takes minutes to start and stop on 2 cores; joblib's sweep stays
def test_a_two_job_sweep_runs_on_a_local_ray_instance(tmp_path, ray_cluster, monkeypatch):
    address, env = ray_cluster
    for key in ("RAY_AUTH_TOKEN_PATH", "RAY_USAGE_STATS_ENABLED"):
        monkeypatch.setenv(key, env[key])
    succeed(
        "-m",
        "hydra/launcher=ray_cluster",
        f"hydra.launcher.ray.init.address={address}",
        "slope=-5,5",
        *SMALL,
        cwd=tmp_path,
    )
    results = sorted((tmp_path / "outputs" / "multirun").rglob("result.json"))
    assert len(results) == 2
    assert {json.loads(p.read_text())["slope_deg"] for p in results} == {-5.0, 5.0}
    parents, _ = mlflow_runs(tmp_path)
    assert len(parents) == 2


def tracked_slope_study(root: Path, sweep: Path, slopes: list[float]) -> str:
    """Parent runs in ``<root>/outputs/mlflow.db`` as a sweep tracks them: tagged with the sweep's
    resolved folder, each with its ``result.json``."""
    from mlflow.tracking import MlflowClient

    from allibot.record.results import save_result
    from tests.report_records import slope_study_run

    uri = f"sqlite:///{root / 'outputs' / 'mlflow.db'}"
    client = MlflowClient(tracking_uri=uri)
    experiment = client.create_experiment("allibot", artifact_location=str(root / "outputs" / "artifacts"))
    for n, slope in enumerate(slopes):
        run = client.create_run(experiment, tags={"mode": "optimize", "sweep": str(sweep.resolve())})
        record = root / "records" / str(n) / "result.json"
        record.parent.mkdir(parents=True)
        save_result(record, slope_study_run(slope, 0))
        client.log_artifact(run.info.run_id, str(record))
        client.set_terminated(run.info.run_id)
    return uri


def report_process(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    from tests.allibot_cli import python

    return python("-m", "allibot.report", *args, "--no-mlflow", cwd=cwd)


def test_report_of_an_experiment_beside_a_folder_of_its_name_and_of_a_relative_sweep(tmp_path):
    """At the repository's root ``allibot`` is the package folder too; a folder without runs is
    not a run folder, and ``--sweep outputs/multirun/...`` is the sweep's folder, relative."""
    (tmp_path / "allibot" / "gait").mkdir(parents=True)  # no __init__.py: this checkout's package is imported
    (tmp_path / "allibot" / "gait" / "trot.py").write_text("")
    sweep = tmp_path / "outputs" / "multirun" / "2026-01-01" / "10-00-00"
    uri = tracked_slope_study(tmp_path, sweep, [-5.0, 5.0])
    out = report_process("allibot", "--tracking-uri", uri, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "the MLflow experiment 'allibot'" in out.stderr and "holds no run" in out.stderr
    assert "(2 optimizations)" in out.stdout
    assert (tmp_path / "outputs" / "reports" / "allibot" / "report.md").exists()
    relative = "outputs/multirun/2026-01-01/10-00-00"
    out = report_process("allibot", "--sweep", relative, "--tracking-uri", uri, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "(2 optimizations)" in out.stdout and f"sweep {sweep}" in out.stderr
    other = report_process("allibot", "--sweep", "outputs/multirun/elsewhere", "--tracking-uri", uri, cwd=tmp_path)
    assert other.returncode != 0 and "no completed optimization of the sweep" in other.stderr


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_a_sweep_against_an_unreachable_tracking_server_stops_in_one_line_before_its_first_job(tmp_path, launcher):
    import time

    from tests.allibot_cli import allibot

    uri = f"http://127.0.0.1:{free_port()}"  # taken and given back: nothing listens there
    started = time.monotonic()
    out = allibot(
        "-m",
        "optimizer.max_evaluations=3,4",
        f"tracking.uri={uri}",
        f"hydra/launcher={launcher}",
        cwd=tmp_path,
        timeout=60,
    )
    took = time.monotonic() - started
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines == [
        f"allibot: error: tracking.uri: no MLflow server answers at '{uri}' ([Errno 111] Connection refused); "
        "no job of the sweep was started"
    ]
    assert took < 10, took
    assert not list(tmp_path.glob("outputs/multirun/*/*/result.json"))  # no job ran
