"""Figures logged with each optimization: convergence and the best trial's paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from allibot.record.results import OptimizationResult, Trial
from allibot.tracking.events import RunListener
from allibot.tracking.messages import best_trajectory_title
from allibot.tracking.trajectories import load_trajectories


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display on a robot host or in CI)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def saved(plt, fig, ax, path: Path, **legend) -> Path:
    """Legend, grid, tight layout; written to ``path`` and closed."""
    ax.legend(**legend)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def convergence_plot(
    trials: list[Trial], best_so_far: list[float | None], baseline: float | None, path: Path
) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    xs = np.arange(1, len(trials) + 1)
    means = [np.nan if (m := t.measurement.mean_speed_cm_s) is None else m for t in trials]
    ax.plot(xs, means, "o", color="tab:blue", label="trial mean speed")
    ax.step(
        xs,
        [b if b is not None else np.nan for b in best_so_far],
        where="post",
        color="tab:green",
        label="best so far",
    )
    if baseline is not None:
        ax.axhline(baseline, color="tab:red", ls="--", label="baseline (hand-tuned)")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("speed (cm/s)")
    return saved(plt, fig, ax, path, loc="lower right", fontsize=8)


def pareto_plot(result: OptimizationResult, path: Path) -> Path:
    """Every measured point's mean speed and cost of transport, and the front through the model's
    predictions at its points (± one standard error)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    trials = (t.measurement for t in result.completed_trials())
    measured = [p for p in trials if p.mean_cost_of_transport is not None]
    ax.plot(
        [p.mean_speed_cm_s for p in measured],
        [p.mean_cost_of_transport for p in measured],
        "o",
        color="0.6",
        label="trials (measured)",
    )
    baseline = result.baseline.measurement if result.baseline else None
    if baseline is not None and baseline.mean_cost_of_transport is not None:
        speed, cost = baseline.mean_speed_cm_s, baseline.mean_cost_of_transport
        ax.plot(speed, cost, "*", ms=11, color="tab:red", label="baseline")
    front = result.pareto_front.points
    points = [p for p in front if None not in (p.predicted_speed_cm_s, p.predicted_cost_of_transport)]
    if points:
        ax.errorbar(
            [p.predicted_speed_cm_s for p in points],
            [p.predicted_cost_of_transport for p in points],
            xerr=[p.predicted_speed_sem_cm_s or 0.0 for p in points],
            yerr=[p.predicted_cost_of_transport_sem or 0.0 for p in points],
            fmt="s-",
            color="tab:green",
            capsize=2,
            label="Pareto front (predicted)",
        )
    ax.set_xlabel("speed (cm/s)")
    ax.set_ylabel("cost of transport")
    return saved(plt, fig, ax, path, loc="upper left", fontsize=8)


def trajectory_plot(
    trajectories: list[np.ndarray], goal_xy: np.ndarray, radius: float, title: str, path: Path
) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    for k, tr in enumerate(trajectories):
        if len(tr):
            ax.plot(tr[:, 1], tr[:, 2], label=f"run {k + 1}")
    ax.add_patch(plt.Circle(tuple(goal_xy), radius, color="tab:red", alpha=0.3, label="goal"))
    ax.plot([0], [0], "ks", label="start")
    reach = max([0.2] + [float(np.abs(tr[:, 2]).max()) * 1.2 for tr in trajectories if len(tr)])
    ax.set_ylim(-reach, reach)
    ax.set_xlabel("x (m, towards the goal)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    return saved(plt, fig, ax, path, fontsize=7)


class Figures(RunListener):
    """At the end of a run: ``convergence.png``, ``pareto.png`` (two objectives) and
    ``best_trajectory.png`` in the run dir; ``names``: the tuned parameters, for the title."""

    def __init__(self, run_dir: Path, goal_xy: np.ndarray, radius_m: float, names: list[str]) -> None:
        self.run_dir, self.goal_xy, self.radius_m, self.names = run_dir, goal_xy, radius_m, names

    def run_finished(self, result: OptimizationResult) -> None:
        baseline = result.baseline.speed_cm_s if result.baseline else None
        convergence_plot(result.trials, result.best_so_far(), baseline, self.run_dir / "convergence.png")
        if result.pareto_front is not None:
            pareto_plot(result, self.run_dir / "pareto.png")
        if (best := result.best) is not None:
            trajectory_plot(
                load_trajectories(self.run_dir, best.index),
                self.goal_xy,
                self.radius_m,
                best_trajectory_title(best, self.names),
                self.run_dir / "best_trajectory.png",
            )


def calibration_plot(points: list[dict], path: Path) -> Path:
    """Predicted against measured speed, before and after calibration (``calibration.json``'s points)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.8, 4.5), dpi=110)
    measured = [p["measured_cm_s"] for p in points]
    held = [p["held_out"] for p in points]
    for key, color, label in (
        ("predicted_before_cm_s", "tab:red", "as configured"),
        ("predicted_after_cm_s", "tab:green", "calibrated"),
    ):
        xs, ys = np.array(measured), np.array([p[key] for p in points])
        fitted = ~np.array(held, dtype=bool)
        ax.plot(xs[fitted], ys[fitted], "o", color=color, label=label)
        if (~fitted).any():
            ax.plot(xs[~fitted], ys[~fitted], "s", mfc="none", color=color, label=f"{label}, held out")
    top = max(max(p["measured_cm_s"], p["predicted_before_cm_s"], p["predicted_after_cm_s"]) for p in points)
    ax.plot([0, top * 1.05], [0, top * 1.05], color="0.6", ls="--", lw=1, label="predicted = measured")
    ax.set_xlabel("measured speed (cm/s)")
    ax.set_ylabel("simulated speed (cm/s)")
    return saved(plt, fig, ax, path, fontsize=8)
