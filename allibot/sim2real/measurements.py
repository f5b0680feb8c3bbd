"""The measured points a calibration fits: from a run's record, a ``result.json``, or a CSV.

A measurement is one parameter point as the robot (or a stand-in) ran it: the gait
parameters, the speed of each run, and where it ran (terrain, slope, gait), so that the
simulator can run the same point in the same place. From a record every measured point
counts: the baseline, each completed trial, and the confirmation. A CSV has a row per
point (docs/calibration.md): ``speed_cm_s`` (the mean), optionally ``terrain``,
``slope_deg``, ``gait``, and notes (``runs``, ``source``, ``baseline_cm_s``, ``improvement``);
every other column is a gait parameter, empty where that row's gait has none.
Lines starting with ``#`` are comments.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from allibot.core.errors import ConfigError
from allibot.record.results import (
    RESULT_FILE,
    EvaluateResult,
    OptimizationResult,
    PointSummary,
    TrialStatus,
    load_result,
)

SPEED_COLUMN = "speed_cm_s"
CONTEXT_COLUMNS = ("terrain", "slope_deg", "gait")
INFO_COLUMNS = ("runs", "source", "baseline_cm_s", "improvement")  # read as notes, not simulated


@dataclass
class Measurement:
    params: dict[str, float]  # the gait parameters the point ran with (a CSV: only those it names)
    speed_cm_s: float  # the measured mean speed
    terrain: str | None = None  # where it ran; None: the calibration's own config
    slope_deg: float | None = None
    gait: str | None = None
    runs: int = 1  # how many runs the mean is over
    source: str = ""  # where it came from (trial index, CSV row and note)

    @property
    def context(self) -> tuple[str | None, float | None, str | None]:
        return self.terrain, self.slope_deg, self.gait


def load_measurements(data: str) -> tuple[list[Measurement], str | None]:
    """The measured points in ``data`` and the MLflow run id they were tracked under (None for a CSV)."""
    path = Path(data)
    if path.is_dir():
        path = path / RESULT_FILE
    if not path.exists():
        raise ConfigError(f"calibrate.data: no such file or run dir '{data}'")
    if path.suffix.lower() == ".csv":
        points, run_id = _from_csv(path), None
    else:
        points, run_id = _from_record(path)
    if not points:
        raise ConfigError(f"calibrate.data: '{data}' holds no measured point with a speed")
    return points, run_id


def _from_record(path: Path) -> tuple[list[Measurement], str | None]:
    try:
        result = load_result(path)
    except Exception as exc:
        what = type(exc).__name__
        raise ConfigError(f"calibrate.data: '{path}' is not an allibot result.json ({what})") from None
    h = result.header
    where = {"terrain": h.terrain, "slope_deg": h.slope_deg, "gait": h.gait}
    if isinstance(result, EvaluateResult):
        measured = result.measurement
        if measured.mean_speed_cm_s is None:
            return [], None
        runs = sum(s is not None for s in measured.speeds_cm_s)
        point = Measurement(dict(measured.params), measured.mean_speed_cm_s, runs=runs, source="evaluate", **where)
        return [point], None
    assert isinstance(result, OptimizationResult)
    named: list[tuple[str, PointSummary]] = []
    if result.baseline is not None:
        named.append(("baseline", result.baseline.measurement))
    named += [(f"trial {t.index}", t.measurement) for t in result.trials if t.status == TrialStatus.COMPLETED]
    if result.confirmation is not None and result.confirmation.status == TrialStatus.COMPLETED:
        named.append(("confirmation", result.confirmation.measurement))
    points = [
        Measurement(dict(p.params), p.mean_speed_cm_s, runs=p.runs, source=name, **where)
        for name, p in named
        if p.mean_speed_cm_s is not None
    ]
    return points, result.mlflow_run_id


def _from_csv(path: Path) -> list[Measurement]:
    lines = [line for line in path.read_text().splitlines() if line.strip() and not line.lstrip().startswith("#")]
    rows = list(csv.DictReader(lines))
    if not rows:
        return []
    columns = list(rows[0])
    if SPEED_COLUMN not in columns:
        raise ConfigError(
            f"calibrate.data: '{path}' has no '{SPEED_COLUMN}' column (the measured mean speed); "
            f"columns: {', '.join(columns)}"
        )
    param_columns = [c for c in columns if c not in (SPEED_COLUMN, *CONTEXT_COLUMNS, *INFO_COLUMNS)]
    points = []
    for n, row in enumerate(rows, start=1):
        where = f"calibrate.data: '{path}' row {n}"
        params = {c: _number(row[c], f"{where}, column {c}") for c in param_columns if row[c] not in ("", None)}
        slope = row.get("slope_deg") or None
        points.append(
            Measurement(
                params,
                _number(row[SPEED_COLUMN], f"{where}, column {SPEED_COLUMN}"),
                terrain=row.get("terrain") or None,
                slope_deg=None if slope is None else _number(slope, f"{where}, column slope_deg"),
                gait=row.get("gait") or None,
                runs=int(_number(row.get("runs") or "1", f"{where}, column runs")),
                source=f"row {n}" + (f": {row['source']}" if row.get("source") else ""),
            )
        )
    return points


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: '{text}' is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{where}: '{text}' is not a finite number")
    return value
