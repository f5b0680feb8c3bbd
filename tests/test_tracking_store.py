"""The sqlite store a run makes from the cached empty template is the store MLflow makes itself.

Written against MLflow 3.18: the template is a store MLflow made and migrated, less its
Default experiment (``allibot/tracking/store.py``, ``empty_store_template``). If a new
MLflow adds rows or schema to a fresh store, the comparison below says where.
"""

from __future__ import annotations

import contextlib
import sqlite3
from pathlib import Path

import pytest
from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

from allibot.tracking.store import artifact_root, create_sqlite_store, empty_store_template, open_client

SCHEMA = "SELECT type, name, sql FROM sqlite_master WHERE name NOT LIKE 'sqlite_%'"
# Timestamps differ between any two stores.
TIME_COLUMNS = {"creation_time", "last_update_time"}


def contents(path: Path) -> dict[str, object]:
    """Every table's schema and rows, times left out, artifact locations made relative to the store."""
    folder = path.parent.resolve().as_uri()
    with contextlib.closing(sqlite3.connect(path)) as db:
        # A table's clauses as a set: MLflow's migrations write a table's constraints in an order
        # that differs from one fresh store to the next (they iterate a set).
        schema = sorted(
            (kind, name, sorted(line.strip().rstrip(",") for line in (sql or "").splitlines()))
            for kind, name, sql in db.execute(SCHEMA)
        )
        tables = {}
        for (name,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'"):
            cursor = db.execute(f'SELECT * FROM "{name}"')
            columns = [column[0] for column in cursor.description]
            tables[name] = sorted(
                tuple(
                    (k, str(v).replace(folder, "<store>"))
                    for k, v in zip(columns, row, strict=True)
                    if k not in TIME_COLUMNS
                )
                for row in cursor
            )
    return {"schema": schema, "tables": tables}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A cache of this module's own, so the first test makes the template (one migration for the module)."""
    folder = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(folder))
        yield folder / "allibot"


def test_a_store_made_from_the_template_is_the_store_mlflow_makes(tmp_path, cache):
    theirs = tmp_path / "theirs" / "mlflow.db"
    theirs.parent.mkdir()
    uri = f"sqlite:///{theirs}"
    SqlAlchemyStore(uri, artifact_root(uri)).engine.dispose()
    for name in ("first", "second"):  # the template made on the way, then taken from the cache
        ours = tmp_path / name / "mlflow.db"
        create_sqlite_store(f"sqlite:///{ours}")
        assert contents(ours) == contents(theirs)
    assert [p.name for p in cache.iterdir()] == [empty_store_template().name]  # one file, no leftovers


def test_a_store_from_the_template_tracks_runs_with_artifacts_beside_it(tmp_path, cache):
    uri = f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}"
    client = open_client(uri)
    default = client.get_experiment("0")
    assert default.name == "Default" and default.artifact_location == f"{artifact_root(uri)}/0"
    experiment = client.create_experiment("allibot", artifact_location=artifact_root(uri))
    run = client.create_run(experiment)
    client.log_metric(run.info.run_id, "mean_speed_cm_s", 4.4)
    assert client.get_run(run.info.run_id).data.metrics == {"mean_speed_cm_s": 4.4}


def test_an_existing_store_is_left_as_it_is(tmp_path, cache):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = open_client(uri)
    experiment = client.create_experiment("kept")
    create_sqlite_store(uri)
    assert open_client(uri).get_experiment(experiment).name == "kept"
