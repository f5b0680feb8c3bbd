"""``result.json`` (the DESIGN.md contract) and crash-safe writes."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

RESULT_FILE = "result.json"
LOG_FILE = "allibot.log"  # the run's log: tracebacks and library chatter, beside the record


def write_json_atomic(path: Path, payload: Any) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(payload, f, indent=2, allow_nan=False)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def result_header(cfg: DictConfig) -> dict[str, Any]:
    """The fields every result.json starts with."""
    return {
        "mode": cfg.mode,
        "backend": cfg.backend.name,
        "terrain": cfg.terrain.name,
        "slope_deg": float(cfg.slope),
        "gait": cfg.gait.name,
        "seed": int(cfg.seed),
    }
