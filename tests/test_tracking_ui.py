"""The MLflow UI opens on the optimization: the README's `mlflow ui` and link, in real headless Chromium."""

from __future__ import annotations

import json
import shlex
import urllib.request
from pathlib import Path

from tests.allibot_cli import ROOT, TINY, allibot, read_record
from tests.mirrored import points
from tests.servers import MlflowServer, chromium, visible_text

README_COMMAND = (
    "mlflow ui --backend-store-uri sqlite:///outputs/mlflow.db --artifacts-destination outputs/mlartifacts"
)
README_LINK = "http://127.0.0.1:5000/#/experiments/1/runs?workflowType=machine_learning&orderByKey=metrics.%60mean_speed_cm_s%60"


def rest(server: MlflowServer, path: str, body: dict | None = None) -> dict:
    """MLflow's REST API: a GET, or a POST of ``body``."""
    data = json.dumps(body).encode() if body is not None else None
    request = urllib.request.Request(
        f"{server.url}/api/2.0/mlflow/{path}", data, {"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=60) as response:
        return json.load(response)


def test_the_readme_link_opens_on_the_optimization_and_its_trials_with_their_speeds(tmp_path, capsys):
    readme = (ROOT / "README.md").read_text()
    assert README_COMMAND in readme and README_LINK in readme
    run_dir = tmp_path / "run"
    out = allibot(*TINY, f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert f"runs page {README_LINK}" in out.stderr  # what the run prints is the README's link
    record = read_record(run_dir)

    command = shlex.split(README_COMMAND)
    backend, artifacts = command[command.index("--backend-store-uri") + 1], command[-1]
    with MlflowServer(backend, Path(artifacts), tmp_path / "mlflow-ui.log", cwd=tmp_path, command="ui") as ui:
        page = README_LINK.replace("http://127.0.0.1:5000", ui.url)
        screenshot = tmp_path / "mlflow-runs-page.png"
        text = visible_text(chromium(page, tmp_path / "chromium-profile", screenshot=screenshot))
        experiment = rest(ui, "experiments/get-by-name?experiment_name=allibot")["experiment"]
        found = rest(ui, "runs/search", {"experiment_ids": ["1"], "max_results": 100})["runs"]
    with capsys.disabled():
        print(f"\nMLflow runs page screenshot: {screenshot}")

    # The model-training layout on the runs table, not the GenAI onboarding.
    assert "Runs" in text and "Model training" in text and "Send your first trace" not in text
    by_id = {run["info"]["run_id"]: run for run in found}
    parent = by_id[record["mlflow_run_id"]]
    assert parent["info"]["run_name"] in text  # the optimization
    for point in points(record):  # each trial, the baseline and the confirmation, with its speed
        run = by_id[point["mlflow_run_id"]]
        speed = {m["key"]: m["value"] for m in run["data"]["metrics"]}["mean_speed_cm_s"]
        assert abs(speed - point["mean_speed_cm_s"]) < 1e-9
        assert run["info"]["run_name"].endswith(f" · {speed:.2f} cm/s") and run["info"]["run_name"] in text
    assert len(found) == 1 + len(points(record))
    assert {"key": "mlflow.experimentKind", "value": "custom_model_development"} in experiment["tags"]
    # Every artifact beside the store, none in the folder the UI was started from.
    assert (tmp_path / "outputs" / "mlartifacts" / record["mlflow_run_id"] / "artifacts" / "result.json").exists()
    assert not (tmp_path / "mlruns").exists() and not (tmp_path / "mlartifacts").exists()
    assert screenshot.stat().st_size > 10_000
