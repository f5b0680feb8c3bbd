"""Shared check for the tracking tests: MLflow holds exactly the record's runs, as the record has them."""

from __future__ import annotations

import pytest
from mlflow.tracking import MlflowClient

PARENT_TAG = "mlflow.parentRunId"


def points(record: dict) -> list[dict]:
    """The record's measured points, each of which must be one closed child run."""
    found = [record["baseline"]] + [t for t in record["trials"] if t["status"] in ("completed", "failed")]
    confirmation = record.get("confirmation")
    if confirmation and confirmation["status"] != "running":
        found.append(confirmation)
    return found


def children_of(client: MlflowClient, parent) -> dict:
    runs = client.search_runs(
        [parent.info.experiment_id], f"tags.`{PARENT_TAG}` = '{parent.info.run_id}'", max_results=10_000
    )
    return {run.info.run_id: run for run in runs}


def assert_mlflow_holds_the_record(client: MlflowClient, record: dict) -> None:
    """One finished parent, and one finished child per measured point with its speed: nothing more."""
    parent = client.get_run(record["mlflow_run_id"])
    assert parent.info.status == "FINISHED"
    assert parent.data.metrics["best_speed_cm_s"] == pytest.approx(record["best"]["speed_cm_s"])
    children = children_of(client, parent)
    expected = points(record)
    assert sorted(children) == sorted(p["mlflow_run_id"] for p in expected)
    for point in expected:
        run = children[point["mlflow_run_id"]]
        speed = point["mean_speed_cm_s"]
        if speed is None:  # every run of the point failed
            assert run.info.status == "FAILED" and run.info.run_name.endswith(" · failed")
            continue
        assert run.info.status == "FINISHED" and run.data.metrics["mean_speed_cm_s"] == pytest.approx(speed)
        assert run.info.run_name.endswith(f" · {speed:.2f} cm/s")
