"""Where runs are tracked: an embedded sqlite store under ``outputs/`` unless ``tracking.uri`` says otherwise.

Parallel writers on one sqlite file can meet "database is locked": every write goes
through ``with_retry``, and the store is created before a sweep's jobs start.
"""

from __future__ import annotations

import random
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from allibot.errors import TrackingError

T = TypeVar("T")
STORE_DIR = Path("outputs")
RETRIES = 8


def default_uri(base: Path | None = None) -> str:
    return f"sqlite:///{((base or Path.cwd()) / STORE_DIR / 'mlflow.db').resolve()}"


def resolve_uri(uri: str | None) -> str:
    return uri or default_uri()


def artifact_root(uri: str) -> str | None:
    """Artifacts of the default sqlite store live beside it (outputs/mlartifacts), not in ./mlruns."""
    if uri.startswith("sqlite:///"):
        return (Path(uri.removeprefix("sqlite:///")).parent / "mlartifacts").resolve().as_uri()
    return None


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


def check_server(uri: str) -> None:
    """One line naming ``tracking.uri`` when no tracking server answers there.

    MLflow retries an absent server for minutes before its traceback; a quick probe of
    the server's ``/health`` says it at once. (The scheme is checked with the config.)
    """
    if not uri.startswith(("http://", "https://")):
        return
    try:
        with urllib.request.urlopen(f"{uri.rstrip('/')}/health", timeout=PROBE_TIMEOUT_S):
            pass
    except urllib.error.HTTPError:
        pass  # the server answered (an auth proxy may refuse /health): MLflow says the rest
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise TrackingError(f"tracking.uri: no MLflow server answers at '{uri}' ({reason})") from None


def ensure_experiment(client, name: str, uri: str) -> str:
    """The experiment's id, creating it (with its artifact location) if needed."""
    if uri.startswith("sqlite:///"):
        Path(uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    existing = with_retry(lambda: client.get_experiment_by_name(name))
    if existing is not None:
        return existing.experiment_id
    try:
        return with_retry(lambda: client.create_experiment(name, artifact_location=artifact_root(uri)))
    except Exception:  # created meanwhile by a parallel job
        found = with_retry(lambda: client.get_experiment_by_name(name))
        if found is None:
            raise
        return found.experiment_id
