"""``optimizer.prior``: the measured points of earlier optimizations, as a prior for this one.

A source is a run dir (or its ``result.json``) or the MLflow run id of an optimization's
parent run. Its points are the baseline, every finished trial and the confirmation: a
completed point by its mean speed, a failed one as what the GP was told of it then
(``FAILED_SPEED_CM_S``). They never enter this run's experiment, budget or best point:
``allibot.optim.prior_gp`` turns them into the GP's prior mean (docs/optimizer.md,
"Starting from a prior").

A source is refused in one line when it is missing, is not an optimization's record, or
tuned another gait or another search space (other parameters, or other bounds).
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from allibot.config.schema import GaitConfig, OptimizerConfig
from allibot.core.errors import ConfigError
from allibot.core.logs import adopt_library_loggers
from allibot.record.results import (
    FAILED_SPEED_CM_S,
    FINISHED,
    GP_GENERATOR,
    RESULT_FILE,
    OptimizationResult,
    PointSummary,
    PriorSource,
    TrialStatus,
    load_result,
)
from allibot.tracking.store import open_client, quiet_fast_client, resolve_uri

KEY = "optimizer.prior"
MLFLOW_RUN_ID = re.compile(r"^[0-9a-f]{32}$")


@dataclass(frozen=True)
class PriorPoints:
    """The earlier runs' points: ``x`` rows in the search space's order, ``y`` in cm/s."""

    sources: tuple[PriorSource, ...]
    x: tuple[tuple[float, ...], ...]
    y: tuple[float, ...]


def prior_sources(value: object) -> list[str]:
    """``optimizer.prior`` as a list of sources: one string, or a list of them."""
    if value is None:
        return []
    items = [value] if isinstance(value, str) else list(value)  # type: ignore[call-overload]
    if not items or not all(isinstance(s, str) and s.strip() for s in items):
        raise ConfigError(f"{KEY}: expected a run dir, an MLflow run id, or a list of them; got {value!r}")
    return [s.strip() for s in items]


def load_prior(
    value: object, gait: str, search_space: dict[str, list[float]], tracking_uri: str | None = None
) -> PriorPoints | None:
    """The points of every source in ``value``, checked against this run's gait and search space;
    an MLflow run id is looked up in ``tracking_uri`` (None: the default store)."""
    sources = prior_sources(value)
    if not sources:
        return None
    names = list(search_space)
    found: list[PriorSource] = []
    xs: list[tuple[float, ...]] = []
    ys: list[float] = []
    for source in sources:
        run_dir, run_id, path = _locate(source, tracking_uri)
        result = _optimization(source, path)
        _check_matches(source, result, gait, search_space)
        points = [(p, _speed(p, generator)) for p, generator in _measured(result)]
        points = [(p, v) for p, v in points if v is not None]
        if not points:
            raise ConfigError(f"{KEY}: '{source}' holds no measured point")
        xs += [tuple(float(p.params[n]) for n in names) for p, _ in points]
        ys += [v for _, v in points]
        h = result.header
        run_id = run_id or result.mlflow_run_id
        found.append(PriorSource(run_dir, run_id, h.backend, h.terrain, h.slope_deg, h.gait, len(points)))
    return PriorPoints(tuple(found), tuple(xs), tuple(ys))


def prior_of(opt: OptimizerConfig, gait: GaitConfig, tracking_uri: str | None) -> PriorPoints | None:
    """``load_prior`` of ``optimizer.prior`` for this gait and search space."""
    return load_prior(opt.prior, gait.name, gait.search_space, tracking_uri) if opt.prior is not None else None


def absolute_sources(value: object) -> list[str]:
    """The sources with run dirs made absolute, so that a resumed run finds them from anywhere."""
    sources = prior_sources(value)
    return [s if MLFLOW_RUN_ID.match(s) and not Path(s).exists() else str(Path(s).resolve()) for s in sources]


def _locate(source: str, tracking_uri: str | None) -> tuple[str, str | None, Path]:
    """(run dir as named, MLflow run id or None, path of its result.json)."""
    path = Path(source)
    if path.exists():
        record = path / RESULT_FILE if path.is_dir() else path
        if not record.exists():
            raise ConfigError(f"{KEY}: '{source}' has no {RESULT_FILE}: not a run dir")
        return str(record.parent.resolve()), None, record
    if MLFLOW_RUN_ID.match(source):
        return _from_mlflow(source, resolve_uri(tracking_uri))
    raise ConfigError(f"{KEY}: no such run dir or MLflow run '{source}'")


def _from_mlflow(run_id: str, uri: str) -> tuple[str, str, Path]:
    """An MLflow parent run: its run dir if it is on this machine, else its result.json artifact."""
    missing = ConfigError(f"{KEY}: no such run dir, nor MLflow run '{run_id}' in {uri}")
    if uri.startswith("sqlite:///") and not Path(uri.removeprefix("sqlite:///")).exists():
        raise missing  # looking must not create a store
    from mlflow.exceptions import MlflowException

    quiet_fast_client()
    client = open_client(uri)
    adopt_library_loggers()
    try:
        run = client.get_run(run_id)
    except MlflowException:
        raise missing from None
    run_dir = run.data.tags.get("run_dir", "")
    if run_dir and (Path(run_dir) / RESULT_FILE).exists():
        return run_dir, run_id, Path(run_dir) / RESULT_FILE
    try:
        folder = client.download_artifacts(run_id, RESULT_FILE, tempfile.mkdtemp(prefix="allibot-prior-"))
    except Exception:
        raise ConfigError(f"{KEY}: MLflow run '{run_id}' has no {RESULT_FILE} (is it an optimization?)") from None
    return run_dir or f"mlflow:{run_id}", run_id, Path(folder)


def _optimization(source: str, path: Path) -> OptimizationResult:
    try:
        result = load_result(path)
    except Exception as exc:
        raise ConfigError(f"{KEY}: '{source}' is not an allibot {RESULT_FILE} ({type(exc).__name__})") from None
    if not isinstance(result, OptimizationResult):
        raise ConfigError(f"{KEY}: '{source}' is a mode={result.header.mode} record, not an optimization's")
    return result


def _check_matches(
    source: str, result: OptimizationResult, gait: str, search_space: dict[str, list[float]]
) -> None:
    if result.header.gait != gait:
        raise ConfigError(f"{KEY}: '{source}' tuned gait {result.header.gait}; this run tunes {gait}")
    theirs = {k: [float(v) for v in b] for k, b in result.search_space.items()}
    ours = {k: [float(v) for v in b] for k, b in search_space.items()}
    if theirs != ours:
        raise ConfigError(f"{KEY}: '{source}' searched {_space(theirs)}; this run searches {_space(ours)}")


def _space(space: dict[str, list[float]]) -> str:
    return "{" + ", ".join(f"{k}: [{lo:g}, {hi:g}]" for k, (lo, hi) in space.items()) + "}"


def _measured(result: OptimizationResult) -> list[tuple[PointSummary, str]]:
    """Each finished point with the generator that chose it (the baseline: "", as a Sobol point)."""
    points: list[tuple[PointSummary, str]] = []
    if result.baseline is not None:
        points.append((result.baseline.measurement, ""))
    points += [(t.measurement, t.generator) for t in result.trials if t.status in FINISHED]
    if result.confirmation is not None and result.confirmation.status == TrialStatus.COMPLETED:
        points.append((result.confirmation.measurement, ""))
    return points


def _speed(point: PointSummary, generator: str) -> float | None:
    """A completed point's mean; a failed GP point as the GP was told (a failed Sobol point was replaced)."""
    if point.mean_speed_cm_s is not None:
        return float(point.mean_speed_cm_s)
    return FAILED_SPEED_CM_S if generator == GP_GENERATOR else None
