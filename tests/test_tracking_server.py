"""A lab's tracking server (docs/tracking.md): a real `mlflow server` on a real PostgreSQL.

A parallel joblib sweep loses no run on it. Killed for 10 s in the middle of an
optimization on the emulated robot and restarted, it loses nothing and stops nothing;
`allibot.sync` pushes what a store misses, and run twice creates nothing twice.
"""

from __future__ import annotations

import re
import shutil
import time
from pathlib import Path

import psycopg
import pytest
from mlflow.tracking import MlflowClient

from allibot.sync.catch_up import main as sync_main
from tests.allibot_cli import TINY, read_record, start, succeed, wait_for_record
from tests.mirrored import assert_mlflow_holds_the_record, points
from tests.servers import MlflowServer, Postgres, emulated_robot

OUTAGE_S = 10.0
BUDGET = 5
# On the emulated robot, whose runs take a few seconds of its real time on any machine: the trials
# after the kill outlast the outage and, nearly always, the server's restart.
ROBOT_RUN = ["optimizer=sobol", "optimizer.repeats=1", "optimizer.confirm_repeats=1", "task.timeout_s=40"]
ROBOT_GOAL_M = 0.3


@pytest.fixture(scope="module")
def lab_server(tmp_path_factory):
    """PostgreSQL on 127.0.0.1, and ``mlflow server`` on it with a served artifact folder."""
    folder = tmp_path_factory.mktemp("lab")
    with (
        Postgres(folder / "postgres.log") as database,
        MlflowServer(database.uri, folder / "artifacts", folder / "mlflow-server.log") as server,
    ):
        yield database, server


def test_a_two_job_parallel_sweep_loses_no_run_on_a_postgresql_backed_server(lab_server, tmp_path):
    database, server = lab_server
    out = succeed(
        "-m",
        "seed=0,1",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        f"tracking.uri={server.url}",
        *TINY,
        cwd=tmp_path,
    )
    sweeps = list((tmp_path / "outputs" / "multirun").glob("*/*"))
    assert len(sweeps) == 1
    records = [read_record(Path(p).parent) for p in sorted(sweeps[0].glob("*/result.json"))]
    assert len(records) == 2 and {r["seed"] for r in records} == {0, 1}
    # A progress line per job, as the optimizer's own lines (parallel jobs may finish together).
    done = re.findall(rf"\[ *[0-9.]+s\] sweep {re.escape(str(sweeps[0]))}: ([12])/2 jobs done", out.stderr)
    assert len(done) == 2 and done[-1] == "2", out.stderr

    client = MlflowClient(tracking_uri=server.url)
    for record in records:
        assert_mlflow_holds_the_record(client, record)
        assert {a.path for a in client.list_artifacts(record["mlflow_run_id"])} >= {"result.json", "config.yaml"}
    experiment = client.get_experiment_by_name("allibot")
    parents = client.search_runs([experiment.experiment_id], f"tags.sweep = '{sweeps[0]}'")
    assert sorted(p.info.run_id for p in parents) == sorted(r["mlflow_run_id"] for r in records)
    # The runs are rows in PostgreSQL, not in a file beside the server.
    expected = sum(1 + len(points(r)) for r in records)
    with psycopg.connect(database.uri) as connection, connection.cursor() as cursor:
        cursor.execute("SELECT count(*) FROM runs WHERE experiment_id = %s", (int(experiment.experiment_id),))
        assert cursor.fetchone()[0] == expected


def finished(record: dict) -> int:
    return sum(t["status"] in ("completed", "failed") for t in record["trials"])


def sync(capsys, *args: str) -> str:
    sync_main(list(args))
    return capsys.readouterr().out


@pytest.fixture
def robot(tmp_path_factory):
    with emulated_robot(tmp_path_factory.mktemp("emulator"), ROBOT_GOAL_M) as overrides:
        yield overrides


def test_the_server_killed_mid_run_for_10_s_loses_nothing_and_the_run_catches_up(
    lab_server, robot, tmp_path, capsys
):
    _, server = lab_server
    run_dir = tmp_path / "run"
    args = [f"tracking.uri={server.url}", *robot, f"optimizer.max_evaluations={BUDGET}", *ROBOT_RUN]
    proc = start(tmp_path, *args, f"hydra.run.dir={run_dir}")
    try:
        wait_for_record(run_dir, proc, lambda r: finished(r) >= 1)
        server.kill()
        killed = time.monotonic()
        during = finished(read_record(run_dir))
        wait_for_record(run_dir, proc, lambda r: finished(r) > during and time.monotonic() - killed >= OUTAGE_S)
        server.start()  # same port, same database
        killed_for = time.monotonic() - killed
        _, stderr = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert stderr.count("stopped answering") == 1, stderr  # said once, not once per call
    assert "Traceback" not in stderr
    record = read_record(run_dir)
    assert record["status"] == "completed" and finished(record) == BUDGET
    if "is back after" in stderr:  # nearly always: the budget outlasts the outage and the server's restart
        assert stderr.count("is back after") == 1, stderr
        caught_up = "in the run"
    else:  # the run ended first, and said how to push the rest
        assert f"not all in MLflow yet: python -m allibot.sync {run_dir}" in stderr
        assert "created" in sync(capsys, str(run_dir))
        caught_up = "by allibot.sync"
        record = read_record(run_dir)  # with the ids of the runs sync created
    with capsys.disabled():
        print(f"\nMLflow caught up {caught_up} after {killed_for:.0f} s without a server")
    assert_mlflow_holds_the_record(MlflowClient(tracking_uri=server.url), record)
    assert "already held every run" in sync(capsys, str(run_dir))  # the catch-up left nothing to push

    # The same record pushed into a store that has none of it, twice: created once.
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy / "run")
    other = f"sqlite:///{copy / 'outputs' / 'mlflow.db'}"
    assert f"created {1 + len(points(record))} run(s)" in sync(capsys, str(copy), "--tracking-uri", other)
    assert "already held every run" in sync(capsys, str(copy), "--tracking-uri", other)
    moved = read_record(copy / "run")
    client = MlflowClient(tracking_uri=other)
    assert_mlflow_holds_the_record(client, moved)
    everything = client.search_runs([client.get_experiment_by_name("allibot").experiment_id])
    assert len(everything) == 1 + len(points(moved))
    assert {a.path for a in client.list_artifacts(moved["mlflow_run_id"])} >= {"result.json", "config.yaml"}


def test_sync_refuses_a_folder_without_an_optimization_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        sync_main([str(tmp_path)])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sync: error: folder: no optimization")
