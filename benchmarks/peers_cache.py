"""What ``bench_peers.py`` keeps between invocations: content keys, finished runs, each task's optimum.

Nothing here imports the project or a peer (numpy and scipy only), so it is cheap to test
(tests/test_peers_cache.py).

- ``digest``: the SHA-256 of a value's canonical JSON (sorted keys): the content key of anything.
- ``objective_key``: a task's objective, from its resolved config (the sections that change what
  a point's runs measure; the tracking store, the mode and the optimizer's own settings left out)
  and a fingerprint, the speeds simulated at a few fixed probe points: a change to the physics
  changes the speeds, so the key, even when no config key moved.
- ``RunStore``: one JSON file per finished run, named by the digest of its key; a file whose key
  does not match, or that cannot be read, is a missing run.
- ``dense_search``: a task's optimum, independent of the methods raced: a scrambled Sobol sweep,
  bounded Nelder-Mead searches from its best points, the searches' best points rechecked with
  fresh runs. Its state is saved after every evaluation, so a stopped search goes on where it
  stopped (it replays its own evaluations from the saved state and repeats none).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

# The config's sections that do not change what a point's runs measure: the mode, the seed (each
# user of the objective sets its own), the tracking store (its URI holds the launch folder), the
# other modes' sections, and the optimizer's settings, but for the retries a failed run gets.
IGNORED_SECTIONS = ("mode", "seed", "resume", "tracking", "calibrate", "evaluate")
OBJECTIVE_OPTIMIZER_KEYS = ("max_retries",)

# The dense search's runs: point indices distinct from every method's (evaluations 0 ... K_E,
# confirmations 10_000 + seed) and from each other's.
SWEEP_POINT = 100_000  # Sobol point i: its own runs, 100_000 + i
LOCAL_POINT = 200_000  # every local-search candidate: the same runs (common random numbers)
RECHECK_POINT = 300_000  # the rechecks: the same fresh runs for every candidate
PROBE_POINT = 400_000  # the fingerprint's probe j: 400_000 + j

Speed = Callable[[np.ndarray, int, int], float]  # (unit point, runs, point index) -> mean speed


def digest(value: Any) -> str:
    """The SHA-256 (hex) of ``value``'s canonical JSON."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def objective_part(config: Mapping[str, Any]) -> dict[str, Any]:
    """The sections of a resolved config (a plain container) that change what a run measures."""
    part = {k: v for k, v in config.items() if k not in IGNORED_SECTIONS}
    optimizer = config.get("optimizer") or {}
    part["optimizer"] = {k: optimizer[k] for k in OBJECTIVE_OPTIMIZER_KEYS if k in optimizer}
    return part


def objective_key(config: Mapping[str, Any], fingerprint: list[float]) -> str:
    """The key of a task's objective: its config's objective part and its fingerprint."""
    return digest({"config": objective_part(config), "fingerprint": fingerprint})


def probe_points(dims: int) -> list[np.ndarray]:
    """The fingerprint's probes, in the unit box: its centre and two points on its diagonal."""
    return [np.full(dims, 0.5), np.full(dims, 0.25), np.full(dims, 0.75)]


def source_digest(root: Path, pattern: str = "*.py") -> str:
    """The digest of every file matching ``pattern`` under ``root`` (relative path and bytes)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob(pattern)):
        if "__pycache__" in path.parts:
            continue
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def write_json(path: Path, value: Any) -> None:
    """Atomically: a reader sees the old file or the new one, never half of one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(value, indent=1))
    tmp.replace(path)


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


class RunStore:
    """Finished runs under ``root``, one file each: ``<label>-<digest of key, 16 hex>.json`` (a label's
    ``/`` makes folders: ``gait5d/ei_plus-seed0``)."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def path(self, label: str, key: Mapping[str, Any]) -> Path:
        parts = ["".join(c if c.isalnum() or c in "-_.=,[]" else "_" for c in part) for part in label.split("/")]
        return self.root.joinpath(*parts[:-1], f"{parts[-1]}-{digest(key)[:16]}.json")

    def get(self, label: str, key: Mapping[str, Any]) -> dict[str, Any] | None:
        stored = read_json(self.path(label, key))
        if not isinstance(stored, dict) or stored.get("key") != json.loads(json.dumps(key, default=str)):
            return None
        return stored["run"]

    def put(self, label: str, key: Mapping[str, Any], run: Mapping[str, Any]) -> Path:
        path = self.path(label, key)
        write_json(path, {"key": key, "run": run})
        return path


@dataclass(frozen=True)
class SearchSettings:
    points: int = 256  # Sobol points
    sobol_runs: int = 3  # runs per Sobol point
    starts: int = 3  # local searches, from the best Sobol points
    local: int = 50  # evaluations per local search (Nelder-Mead's maxfev)
    local_runs: int = 5  # runs per local candidate
    recheck: int = 20  # fresh runs of each local search's best point
    step: float = 0.1  # the initial simplex's edge, in the unit box
    seed: int = 12345  # the Sobol sequence's scrambling

    def runs(self, dims: int) -> int:
        """The most runs the search takes (Nelder-Mead may exceed maxfev by up to ``dims``)."""
        local = self.starts * (self.local + dims) * self.local_runs
        return self.points * self.sobol_runs + local + self.starts * self.recheck


def _simplex(x0: np.ndarray, step: float) -> np.ndarray:
    """x0 and one vertex ``step`` away along each axis, stepping inwards at the box's far side."""
    vertices = [x0]
    for i in range(len(x0)):
        v = x0.copy()
        v[i] = v[i] + step if v[i] + step <= 1.0 else v[i] - step
        vertices.append(v)
    return np.array(vertices)


def dense_search(
    speed: Speed, dims: int, path: Path, settings: SearchSettings, log: Callable[[str], None] = print
) -> dict[str, Any]:
    """The optimum of ``speed`` over the unit box: ``{"unit": point, "value": mean of the recheck
    runs, ...}``, with the stages' results. The state is saved in ``path`` after every evaluation;
    a saved state with other settings is started again."""
    state = read_json(path)
    if not isinstance(state, dict) or state.get("settings") != asdict(settings):
        state = {"settings": asdict(settings), "dims": dims, "sobol": [], "local": [], "recheck": []}
    if "optimum" in state:
        return state

    unit = qmc.Sobol(dims, scramble=True, seed=settings.seed).random(settings.points)
    if len(state["sobol"]) < settings.points:
        log(f"  Sobol sweep: {settings.points} points x {settings.sobol_runs} runs (from {len(state['sobol'])})")
    for i in range(len(state["sobol"]), settings.points):
        state["sobol"].append(speed(unit[i], settings.sobol_runs, SWEEP_POINT + i))
        write_json(path, state)

    order = np.argsort(-np.array(state["sobol"]), kind="stable")[: settings.starts]
    for k, i in enumerate(order):
        if k == len(state["local"]):
            state["local"].append({"start": int(i), "memo": {}, "done": False})
        search = state["local"][k]
        if search["done"]:
            continue
        log(
            f"  local search {k + 1}/{len(order)} from Sobol point {i}: Nelder-Mead, {settings.local} x "
            f"{settings.local_runs} runs"
        )
        memo: dict[str, float] = search["memo"]

        def negative(u: np.ndarray, memo: dict[str, float] = memo) -> float:
            where = json.dumps([float(x) for x in u])
            if where not in memo:
                memo[where] = speed(np.asarray(u, dtype=float), settings.local_runs, LOCAL_POINT)
                write_json(path, state)
            return -memo[where]

        minimize(
            negative,
            unit[i],
            method="Nelder-Mead",
            bounds=[(0.0, 1.0)] * dims,
            options={
                "maxfev": settings.local,
                "initial_simplex": _simplex(unit[i], settings.step),
                "xatol": 1e-4,
                "fatol": 1e-4,
            },
        )
        best = max(memo, key=memo.__getitem__)
        search.update(done=True, best=json.loads(best), best_value=memo[best], evaluations=len(memo))
        write_json(path, state)

    candidates = [s["best"] for s in state["local"]]
    if len(state["recheck"]) < len(candidates):
        log(f"  recheck: the {len(candidates)} local searches' best points, {settings.recheck} fresh run(s) each")
    for u in candidates[len(state["recheck"]) :]:
        state["recheck"].append(speed(np.array(u), settings.recheck, RECHECK_POINT))
        write_json(path, state)

    k = int(np.argmax(state["recheck"]))
    state["optimum"] = {"unit": candidates[k], "value": state["recheck"][k], "search": k}
    write_json(path, state)
    return state
