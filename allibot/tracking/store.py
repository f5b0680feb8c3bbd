"""Where runs are tracked: an embedded sqlite store under ``outputs/`` unless ``tracking.uri`` says otherwise.

Parallel writers on one sqlite file can meet "database is locked": every write goes
through ``with_retry``, and the store is created before a sweep's jobs start. The
experiment is tagged a model-development one; what opens MLflow's UI on its runs is the link's
``workflowType`` (docs/tracking.md, "Landing on the runs").
"""

from __future__ import annotations

import base64
import configparser
import contextlib
import os
import random
import shutil
import sqlite3
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from allibot.core.errors import TrackingError

T = TypeVar("T")
STORE_DIR = Path("outputs")
RETRIES = 8
# The experiment's kind, the tag MLflow's UI writes for one. MLflow 3.18's UI does not read
# it to choose its layout (upstream's mlflow/mlflow issue 24498); it says what the experiment is.
EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"
# The runs page, ranked by trial speed. ``workflowType`` is the one thing MLflow 3.18's UI takes its layout
# from before the browser's stored toggle, whose default is GenAI onboarding (docs/tracking.md).
RUNS_PAGE = "#/experiments/{id}/runs?workflowType=machine_learning&orderByKey=metrics.%60mean_speed_cm_s%60"
UI_URL = "http://127.0.0.1:5000"  # where ``mlflow ui`` serves by default


def default_uri(base: Path | None = None) -> str:
    return f"sqlite:///{((base or Path.cwd()) / STORE_DIR / 'mlflow.db').resolve()}"


def resolve_uri(uri: str | None) -> str:
    return uri or default_uri()


def artifact_root(uri: str) -> str | None:
    """Artifacts of the default sqlite store live beside it (outputs/mlartifacts), not in ./mlruns."""
    if uri.startswith("sqlite:///"):
        return (Path(uri.removeprefix("sqlite:///")).parent / "mlartifacts").resolve().as_uri()
    return None


def runs_page(uri: str, experiment_id: str) -> str:
    """The experiment's runs page: on the server itself, or on ``mlflow ui`` for a sqlite store."""
    base = uri.rstrip("/") if uri.startswith(("http://", "https://")) else UI_URL
    return f"{base}/{RUNS_PAGE.format(id=experiment_id)}"


def with_retry(call: Callable[[], T]) -> T:
    """Retry a tracking call that met a locked sqlite database (concurrent writers)."""
    for attempt in range(RETRIES):
        try:
            return call()
        except Exception as exc:  # MLflow wraps the sqlite error in its own exceptions
            if "locked" not in str(exc).lower() or attempt == RETRIES - 1:
                raise
            time.sleep(0.1 * 2**attempt * (1 + random.random()))
    raise AssertionError("unreachable")


PROBE_TIMEOUT_S = 5.0
# Any request but /health: MLflow's basic-auth app asks every one for credentials. This one is
# answered by every MLflow server to any user who may log in (the list is what the user may read).
CREDENTIALS_PROBE = "/api/2.0/mlflow/experiments/search?max_results=1"
REFUSED = (401, 403)  # unauthenticated, forbidden
CREDENTIALS_HINT = "set MLFLOW_TRACKING_USERNAME and MLFLOW_TRACKING_PASSWORD"
# MLflow's client signs with these instead of a user and password: a probe could not send the same.
OTHER_AUTH = ("MLFLOW_TRACKING_AUTH", "MLFLOW_TRACKING_AWS_SIGV4")


def check_server(uri: str) -> None:
    """One line naming ``tracking.uri`` when no tracking server answers there, or when it refuses
    the credentials MLflow's client would send it (HTTP 401 or 403).

    MLflow retries an absent server for minutes before its traceback; a quick probe of
    the server's ``/health`` says it at once. A refused request would otherwise stop the run
    only once MLflow first needs the server. (The scheme is checked with the config.) The
    line never holds the password.
    """
    if (reason := unreachable(uri)) is not None:
        raise TrackingError(f"tracking.uri: no MLflow server answers at '{uri}' ({reason})")
    if (code := refused(uri)) is not None:
        sent = "the credentials" if _authorization() else "a request without credentials"
        raise TrackingError(f"tracking.uri: {uri} refused {sent} (HTTP {code}); {CREDENTIALS_HINT}")


def refused(uri: str, timeout: float = PROBE_TIMEOUT_S) -> int | None:
    """The status (401 or 403) with which the server at ``uri`` refuses a request carrying the
    credentials MLflow's client would send; None when it does not refuse, cannot be asked (not
    a server, another kind of authentication configured), or fails otherwise (MLflow says that)."""
    if not uri.startswith(("http://", "https://")) or any(_is_set(name) for name in OTHER_AUTH):
        return None
    request = urllib.request.Request(f"{uri.rstrip('/')}{CREDENTIALS_PROBE}", headers=_authorization())
    try:
        with urllib.request.urlopen(request, timeout=timeout):
            return None
    except urllib.error.HTTPError as exc:
        exc.close()
        return exc.code if exc.code in REFUSED else None
    except (urllib.error.URLError, OSError):
        return None


def _is_set(name: str) -> bool:
    value = os.environ.get(name, "").strip().lower()
    return value not in ("", "false", "0")


def _authorization() -> dict[str, str]:
    """The ``Authorization`` header MLflow's client sends (``mlflow.utils.credentials`` and
    ``rest_utils.http_request``): Basic from ``MLFLOW_TRACKING_USERNAME`` and
    ``MLFLOW_TRACKING_PASSWORD`` (each falling back on ``~/.mlflow/credentials``), else Bearer
    ``MLFLOW_TRACKING_TOKEN``; empty when none is set. Read here, not imported: importing MLflow
    would delay the run's first line, which the single run's check comes before."""
    saved = configparser.ConfigParser()
    with contextlib.suppress(configparser.Error):  # a file MLflow cannot read either: it says so then
        saved.read(Path("~/.mlflow/credentials").expanduser())
    in_file = saved["mlflow"] if saved.has_section("mlflow") else {}
    user, password = (
        os.environ.get(name) or in_file.get(name.lower())
        for name in ("MLFLOW_TRACKING_USERNAME", "MLFLOW_TRACKING_PASSWORD")
    )
    if user and password:
        return {"Authorization": "Basic " + base64.standard_b64encode(f"{user}:{password}".encode()).decode()}
    if token := os.environ.get("MLFLOW_TRACKING_TOKEN"):
        return {"Authorization": f"Bearer {token}"}
    return {}


def unreachable(uri: str, timeout: float = PROBE_TIMEOUT_S) -> str | None:
    """Why no tracking server answers at ``uri``; None when one does (or the store is a file)."""
    if not uri.startswith(("http://", "https://")):
        return None
    try:
        with urllib.request.urlopen(f"{uri.rstrip('/')}/health", timeout=timeout):
            return None
    except urllib.error.HTTPError:
        return None  # the server answered (an auth proxy may refuse /health): MLflow says the rest
    except (urllib.error.URLError, OSError) as exc:
        return str(getattr(exc, "reason", exc))


def quiet_fast_client() -> None:
    """MLflow's client as allibot uses it (set these variables to override): no link printed for
    every run it closes (each optimization prints its runs page once), and one try per request,
    where MLflow would retry a lost server for minutes (the record is kept, MLflow catches up later)."""
    os.environ.setdefault("MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT", "true")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "0")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "20")


def create_sqlite_store(uri: str) -> None:
    """A new sqlite store whose every experiment, MLflow's ``Default`` included, keeps its artifacts
    under ``outputs/mlartifacts`` (a client left to itself puts ``Default`` in ``./mlruns``).

    The new file is a copy of ``empty_store_template()``: MLflow would otherwise run its
    whole chain of schema migrations in every new store, at the start of every run and test
    (docs/tracking.md). The copy is linked into place only where no store is yet, so a job that
    races another for the same store keeps the one that won."""
    path = Path(uri.removeprefix("sqlite:///"))
    if path.exists():
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    try:
        template = empty_store_template()
        copy = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        shutil.copyfile(template, copy)
        try:
            os.link(copy, path)
        except FileExistsError:
            pass
        finally:
            copy.unlink()
    except OSError:  # no cache to write (a read-only home): MLflow migrates the new store itself
        pass
    # Opening the store gives it MLflow's Default experiment, with this store's artifact root.
    with_retry(lambda: SqlAlchemyStore(uri, artifact_root(uri)).engine.dispose())


def empty_store_template() -> Path:
    """A sqlite store at this MLflow version's schema with no experiment in it, made once per
    MLflow version in the user's cache (``$XDG_CACHE_HOME/allibot``, or ``~/.cache/allibot``).

    MLflow has no public call for "the schema, empty": the template is a store MLflow made
    and migrated itself, less the one row it adds, its Default experiment (which every
    store opened from the copy gets anew, with its own artifact root). The one private
    step, that DELETE, is checked against a store MLflow makes by tests/test_tracking_store.py."""
    import mlflow
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "allibot"
    template = cache / f"mlflow-{mlflow.__version__}-empty.db"
    if template.exists():
        return template
    cache.mkdir(parents=True, exist_ok=True)
    partial = cache / f".{template.name}.{os.getpid()}.tmp"
    try:
        SqlAlchemyStore(f"sqlite:///{partial}", (cache / "unused-artifacts").as_uri()).engine.dispose()
        with contextlib.closing(sqlite3.connect(partial)) as db, db:
            db.execute("DELETE FROM experiments")  # MLflow's Default: each copy gets its own
        os.replace(partial, template)  # whole or not at all; a racing process wrote the same schema
    finally:
        partial.unlink(missing_ok=True)
    return template


def open_client(uri: str):
    """An ``MlflowClient`` on ``uri``; a sqlite store is created first, as ``create_sqlite_store`` says
    (the client creates one on its own as soon as it is made)."""
    if uri.startswith("sqlite:///"):
        create_sqlite_store(uri)
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def ensure_experiment(client, name: str, uri: str) -> str:
    """The experiment's id, creating it (artifact location, model-development kind) if needed."""
    existing = with_retry(lambda: client.get_experiment_by_name(name))
    if existing is not None:
        if existing.tags.get(EXPERIMENT_KIND_TAG) is None:  # an experiment made without the tag: add it
            with_retry(
                lambda: client.set_experiment_tag(existing.experiment_id, EXPERIMENT_KIND_TAG, EXPERIMENT_KIND)
            )
        return existing.experiment_id
    tags = {EXPERIMENT_KIND_TAG: EXPERIMENT_KIND}
    try:
        return with_retry(lambda: client.create_experiment(name, artifact_location=artifact_root(uri), tags=tags))
    except Exception:  # created meanwhile by a parallel job
        found = with_retry(lambda: client.get_experiment_by_name(name))
        if found is None:
            raise
        return found.experiment_id
