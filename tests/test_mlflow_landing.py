"""Where MLflow's UI lands a new user, in real headless Chromium with an empty profile (no local storage):
on GenAI onboarding by MLflow's own home page, which is upstream's, unless Model training was clicked
there once (docs/tracking.md, "Landing on the runs", says each of these and why). That the link allibot
prints lands on the runs is tests/test_tracking_ui.py's.

A test here that fails on another MLflow than 3.18 may mean MLflow now does better: the section is then
to be rewritten, not the test loosened."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from allibot.tracking.store import EXPERIMENT_KIND, EXPERIMENT_KIND_TAG
from tests.allibot_cli import TINY, allibot, read_record
from tests.servers import Browser, MlflowServer

ONBOARDING = "Send your first trace"  # MLflow's GenAI overview of an experiment without traces
STORED_WORKFLOW = "localStorage.getItem('mlflow.workflowType_v1')"  # the sidebar toggle's choice, as JSON


@dataclass
class Landing:
    """A store made by a default optimization, and ``mlflow ui`` on it."""

    ui: MlflowServer
    experiment_id: str
    parent_run: str  # the optimization's run name


@pytest.fixture(scope="module")
def landing(tmp_path_factory) -> Iterator[Landing]:
    folder = tmp_path_factory.mktemp("landing")
    out = allibot(*TINY, f"hydra.run.dir={folder / 'run'}", cwd=folder)
    assert out.returncode == 0, out.stderr
    record = read_record(folder / "run")
    client = MlflowClient(tracking_uri=f"sqlite:///{folder / 'outputs' / 'mlflow.db'}")
    parent = client.get_run(record["mlflow_run_id"])
    ui = MlflowServer(
        "sqlite:///outputs/mlflow.db", Path("outputs/mlartifacts"), folder / "mlflow-ui.log", folder, "ui"
    )
    with ui:
        yield Landing(ui, parent.info.experiment_id, parent.info.run_name)


def open_home_page(browser: Browser, landing: Landing) -> str:
    """Open MLflow's home page and wait for its "Recent Experiments" link to allibot's experiment (MLflow's
    own link, with no parameter); that link's selector. Waited for by the title first: the page it
    replaces may show a link to the experiment too."""
    browser.open(f"{landing.ui.url}/#/")
    browser.wait_for("document.title.startsWith('Home - ')", "MLflow's home page")
    return f'a[href="#/experiments/{landing.experiment_id}"]'


def wait_for_runs_table(browser: Browser, *runs: str) -> str:
    """The page's text once it shows the experiment's runs table with these runs in it (their names)."""
    shown = "".join(f" && document.body.innerText.includes({json.dumps(name)})" for name in runs)
    browser.wait_for(f"document.title.startsWith('Runs - '){shown}", f"the runs table with {', '.join(runs)}")
    return browser.text()


def test_the_home_page_link_lands_a_new_browser_on_genai_onboarding_whatever_the_experiment_tag(landing, tmp_path):
    """Upstream's (mlflow/mlflow issue 24498): 3.18 does not read the tag allibot sets to choose the layout."""
    experiment = MlflowClient(tracking_uri=landing.ui.url).get_experiment(landing.experiment_id)
    assert experiment.tags[EXPERIMENT_KIND_TAG] == EXPERIMENT_KIND
    with Browser(tmp_path / "profile", tmp_path / "chromium.log") as browser:
        browser.click(open_home_page(browser, landing))
        browser.wait_for(f"document.body.innerText.includes({json.dumps(ONBOARDING)})", "GenAI onboarding")
        assert browser.evaluate("document.title").startswith("Overview - ")


def test_model_training_clicked_once_on_the_home_page_is_kept_and_its_link_then_lands_on_the_runs(
    landing, tmp_path
):
    profile = tmp_path / "profile"
    with Browser(profile, tmp_path / "chromium.log") as browser:
        home_page_link = open_home_page(browser, landing)
        browser.click("[role=button]", "Model training")
        browser.wait_for(STORED_WORKFLOW, "the toggle's choice stored")
        browser.click(home_page_link)
        assert ONBOARDING not in wait_for_runs_table(browser, landing.parent_run)
    with Browser(profile, tmp_path / "chromium.log") as browser:  # the same browser, started again
        browser.click(open_home_page(browser, landing))
        assert ONBOARDING not in wait_for_runs_table(browser, landing.parent_run)
        assert browser.evaluate(STORED_WORKFLOW) == '"machine_learning"'
