"""Each measured point's paths, one file per point under the run dir's ``trajectories/``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from allibot.tracking.events import Kind, Point, PointFinished, RunListener

TRAJECTORY_DIR = "trajectories"
EVERY = 5  # of the episode's samples kept: 10 Hz is plenty for a figure


def trajectory_file(run_dir: Path, point: Point) -> Path:
    """``baseline.npz``, ``trial-003.npz`` (the Ax index), ``confirmation.npz``, ``confirmation_slope+2.npz``."""
    if point.kind == Kind.BASELINE:
        name = "baseline"
    elif point.kind == Kind.TRIAL:
        name = trial_file_name(point.seed_point)
    else:
        name = "confirmation" if point.slope_deg is None else f"confirmation_slope{point.slope_deg:+g}"
    return run_dir / TRAJECTORY_DIR / f"{name}.npz"


def trial_file_name(index: int) -> str:
    return f"trial-{index:03d}"


class TrajectoryFiles(RunListener):
    """Writes ``run0``, ``run1`` ... arrays (rows of time, x, y ...) per point."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir

    def point_finished(self, event: PointFinished) -> None:
        path = trajectory_file(self.run_dir, event.point)
        path.parent.mkdir(exist_ok=True)
        np.savez_compressed(path, **{f"run{k}": t[::EVERY] for k, t in enumerate(event.trajectories)})


def load_trajectories(run_dir: Path, index: int) -> list[np.ndarray]:
    """The paths of trial ``index``, as ``TrajectoryFiles`` wrote them."""
    saved = np.load(run_dir / TRAJECTORY_DIR / f"{trial_file_name(index)}.npz")
    return [saved[k] for k in saved.files]
