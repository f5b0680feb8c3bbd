"""``mode=optimize``: the thesis's procedure (chapter 6), recorded trial by trial.

Baseline first (the hand-tuned ``gait.params``, same repeats, attached to the experiment
so it informs the surrogate, outside K_E), then K_E evaluations: K_S Sobol seed points
and the GP with K_A. After every trial ``result.json`` and the Ax experiment are written
atomically and the trial's MLflow child run is closed. ``resume=<run dir>`` continues
from the record; Ctrl-C abandons the running trial, saves, and says how to resume.
"""

from __future__ import annotations

import subprocess
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from allibot.config.compose import CONF_DIR
from allibot.config.validate import validate
from allibot.errors import EXIT_FAILED, EXIT_INTERRUPTED
from allibot.experiment import Experiment, PointResult
from allibot.optim.ax_loop import AxLoop
from allibot.optim.interrupts import DeferredInterrupts
from allibot.optim.record import ABANDONED, COMPLETED, RunRecord
from allibot.progress import Progress
from allibot.results import LOG_FILE, result_header
from allibot.tracking.mlflow_tracker import MlflowTracker
from allibot.tracking.plots import convergence_plot, trajectory_plot
from allibot.tracking.store import resolve_uri

CONFIG_FILE = "config.yaml"
TRAJECTORY_DIR = "trajectories"


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=CONF_DIR.parent, capture_output=True, text=True, timeout=5
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def fmt(params: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:.3g}" for k, v in params.items())


def speed(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f} cm/s"


class Optimization:
    def __init__(self, cfg: DictConfig, run_dir: Path, progress: Progress, sweep: str | None) -> None:
        self.resumed = cfg.resume is not None
        if self.resumed:
            run_dir = Path(cfg.resume).resolve()
            cfg = OmegaConf.load(run_dir / CONFIG_FILE)
            validate(cfg)
        # The store first: a tracking.uri that cannot be used stops here, before any file is written.
        self.tracker = MlflowTracker(resolve_uri(cfg.tracking.uri), cfg.tracking.experiment)
        if self.resumed:
            self.record = RunRecord.load(run_dir)
        else:
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / CONFIG_FILE).write_text(OmegaConf.to_yaml(cfg, resolve=True))
            settings = {
                "optimizer": OmegaConf.to_container(cfg.optimizer, resolve=True),
                "search_space": OmegaConf.to_container(cfg.gait.search_space, resolve=True),
            }
            self.record = RunRecord.start(run_dir, result_header(cfg), settings)
        self.cfg, self.run_dir, self.progress, self.sweep = cfg, run_dir, progress, sweep
        self.budget = int(cfg.optimizer.max_evaluations)
        self.repeats = int(cfg.optimizer.repeats)
        self.experiment = Experiment(cfg)
        self.ax = AxLoop(cfg)
        self._current: tuple[int, dict, str | None] | None = None
        self._doing = "starting"  # what the loop is doing, for the one-line error
        self.interrupts = DeferredInterrupts()

    # ----------------------------------------------------------------------------------
    def run(self) -> dict:
        with self.interrupts:
            try:
                self._start_or_resume()
                while self.record.used_budget() < self.budget:
                    self.interrupts.checkpoint()
                    self._trial()
                self.record.data["status"] = COMPLETED
                self._doing = "writing the summary"
                self._finish()
                return self.record.data
            except KeyboardInterrupt:
                self._stop("interrupted", "interrupted (Ctrl-C)", parent_status="KILLED")
                self.progress.log(
                    f"interrupted: {self.record.used_budget()}/{self.budget} evaluations kept; "
                    f"resume with: python -m allibot resume={self.run_dir}"
                )
                raise SystemExit(EXIT_INTERRUPTED) from None
            except Exception as exc:  # anything unexpected: keep the record, say so in one line
                self._failed(exc)
                raise SystemExit(EXIT_FAILED) from None
            finally:
                self.experiment.close()

    def _start_or_resume(self) -> None:
        cfg = self.cfg
        if self.resumed:
            for trial in self.record.abandon_interrupted("interrupted; replaced after resume"):
                if trial.get("mlflow_run_id"):
                    self.tracker.kill_child(trial["mlflow_run_id"], trial["reason"])
            # A kill between saving the record and closing the MLflow run leaves that run open.
            for point in self.record.finished_points():
                if point.get("mlflow_run_id") and self.tracker.is_running(point["mlflow_run_id"]):
                    self.tracker.finish_child(point["mlflow_run_id"], point, point["status"])
            pending = self.record.data.get("baseline_mlflow_run_id")
            if self.record.data["baseline"] is None and pending:
                self.tracker.kill_child(pending, "interrupted; baseline run again after resume")
            self.tracker.reopen_parent(self.record.data["mlflow_run_id"])
            self.record.data["status"] = "running"
            if self.record.data["baseline"] is not None:
                self.ax.replay(self.record)
            self.record.save()
            self.progress.log(
                f"resumed {self.run_dir}: {self.record.used_budget()}/{self.budget} evaluations done"
            )
        else:
            tags = {
                "backend": cfg.backend.name,
                "terrain": cfg.terrain.name,
                "slope_deg": str(cfg.slope),
                "gait": cfg.gait.name,
                "optimizer": cfg.optimizer.name,
                "acquisition": cfg.optimizer.acquisition,
                "git_commit": git_commit(),
                "run_dir": str(self.run_dir),
                "mode": "optimize",
            }
            if self.sweep:
                tags["sweep"] = self.sweep
            name = f"{cfg.gait.name}-{cfg.terrain.name}-{cfg.slope:+g}-{cfg.optimizer.name}-K{self.budget}"
            params = {
                **{f"optimizer.{k}": v for k, v in OmegaConf.to_container(cfg.optimizer, resolve=True).items()},
                **{f"baseline.{k}": v for k, v in self.experiment.baseline_params.items()},
                **{f"search_space.{k}": list(v) for k, v in cfg.gait.search_space.items()},
                "seed": cfg.seed,
                "slope_deg": cfg.slope,
                "terrain": cfg.terrain.name,
                "backend": cfg.backend.name,
                "gait": cfg.gait.name,
                "goal_distance_m": cfg.task.goal_distance_m,
            }
            self.record.data["mlflow_run_id"] = self.tracker.start_parent(name, tags, params)
            self.record.save()
            self.progress.log(
                f"optimize {cfg.gait.name} on {cfg.terrain.name} {cfg.slope:+g} deg "
                f"({cfg.backend.name}): K_E={self.budget}, K_S={cfg.optimizer.seed_points}, "
                f"{cfg.optimizer.acquisition}, {self.repeats} repeat(s); run dir {self.run_dir}"
            )
        if self.record.data["baseline"] is None:
            self._baseline()

    def _baseline(self) -> None:
        params = self.experiment.baseline_params
        run_id = self.tracker.start_child("baseline", params, {"trial": "baseline"})
        self.record.data["baseline_mlflow_run_id"] = run_id
        self.record.save()
        self._current = (-1, {}, run_id)
        with self.interrupts.interruptible():
            point = self.experiment.evaluate_point(params, self.repeats, point=0)
        self.ax.attach_baseline(point)
        self.record.set_baseline(point, run_id)
        self.tracker.finish_child(run_id, self.record.data["baseline"], self.record.data["baseline"]["status"])
        self._save_trajectories("baseline", point)
        self.ax.save(self.run_dir)
        self.record.save()
        self._current = None
        self.progress.log(f"baseline {fmt(params)}: {speed(point.mean_speed_cm_s)}")

    def _trial(self) -> None:
        self._doing = f"choosing trial {self.record.used_budget() + 1}"
        index, tuned, node = self.ax.next_trial()
        params = self.experiment.params_with(tuned)
        n = self.record.used_budget() + 1
        run_id = self.tracker.start_child(f"trial-{n:03d}", params, {"trial": str(index), "generator": node})
        trial = self.record.begin_trial(index, tuned, node, run_id)
        self._current = (index, trial, run_id)
        self._doing = f"trial {n} [{node}]"
        self.progress.update(f"trial {n}/{self.budget} [{node}] {fmt(tuned)} ...")
        with self.interrupts.interruptible():
            point = self.experiment.evaluate_point(
                params,
                self.repeats,
                point=index,
                on_episode=lambda k, e: self.progress.update(
                    f"trial {n}/{self.budget} [{node}] run {k + 1}/{self.repeats}: {speed(e.speed_cm_s)}"
                ),
            )
        self.ax.tell(index, point)
        self.record.finish_trial(trial, point)
        self.tracker.finish_child(run_id, trial, trial["status"])
        self._save_trajectories(f"trial-{index:03d}", point)
        self.ax.save(self.run_dir)
        self._current = None
        best = self.record.data["best"]
        self.tracker.log_progress(n, best["speed_cm_s"] if best else None)
        self.progress.log(
            f"trial {n}/{self.budget} [{node}] {fmt(tuned)}: {speed(point.mean_speed_cm_s)}"
            + (f" ({trial['status']}: {point.reason})" if point.failed else "")
            + f"; best {speed(best['speed_cm_s'] if best else None)}"
        )

    def _save_trajectories(self, name: str, point: PointResult) -> None:
        folder = self.run_dir / TRAJECTORY_DIR
        folder.mkdir(exist_ok=True)
        arrays = {f"run{k}": e.trajectory[::5] for k, e in enumerate(point.episodes)}  # 10 Hz is plenty
        np.savez_compressed(folder / f"{name}.npz", **arrays)

    def _finish(self) -> None:
        data = self.record.data
        plots = []
        convergence = self.run_dir / "convergence.png"
        baseline = data["baseline"]["speed_cm_s"] if data["baseline"] else None
        plots.append(convergence_plot(self.record.trials, self.record.best_so_far(), baseline, convergence))
        best = data["best"]
        if best is not None:
            saved = np.load(self.run_dir / TRAJECTORY_DIR / f"trial-{best['index']:03d}.npz")
            plots.append(
                trajectory_plot(
                    [saved[k] for k in saved.files],
                    self.experiment.task.goal_xy,
                    self.experiment.task.acceptance_radius_m,
                    f"best trial {best['index']}: {fmt(self.ax.tuned(best['params']))}",
                    self.run_dir / "best_trajectory.png",
                )
            )
        self.record.save()
        ax_file = self.ax.save(self.run_dir)
        summary = {
            "best_speed_cm_s": best["speed_cm_s"] if best else None,
            "baseline_speed_cm_s": baseline,
            "improvement_factor": data["improvement_factor"],
            "completed_trials": float(sum(t["status"] == COMPLETED for t in self.record.trials)),
        }
        self.tracker.finish_parent(
            summary,
            best["params"] if best else None,
            [self.record.path, self.run_dir / CONFIG_FILE, ax_file, *plots],
        )
        factor = data["improvement_factor"]
        self.progress.log(
            f"best {speed(best['speed_cm_s'] if best else None)}"
            + (f" at {fmt(self.ax.tuned(best['params']))}" if best else "")
            + f"; baseline {speed(baseline)}"
            + (f"; improvement {factor:.2f}x" if factor else "")
            + f"; wrote {self.record.path}; MLflow run {data['mlflow_run_id']}"
        )

    def _stop(self, status: str, reason: str, parent_status: str) -> None:
        """Keep everything completed: abandon the running trial, save the record, close MLflow.

        The record is saved first; each later step is attempted even if an earlier one
        fails (the tracking server may be the thing that failed), and failures go to the log.
        """
        if self._current is not None:
            index, trial, run_id = self._current
            if index >= 0:
                trial["status"], trial["reason"] = ABANDONED, reason
        self.record.data["status"] = status
        self.record.save()
        steps: list[Callable[[], object]] = []
        if self._current is not None:
            index, _, run_id = self._current
            if index >= 0:
                steps.append(lambda: self.ax.abandon(index, reason))
            if run_id:
                steps.append(lambda: self.tracker.kill_child(run_id, reason))
        steps += [lambda: self.ax.save(self.run_dir), lambda: self.tracker.stop_parent(parent_status)]
        for step in steps:
            try:
                step()
            except Exception:
                self._log_traceback()

    def _failed(self, exc: Exception) -> None:
        self._log_traceback()
        first = (str(exc).strip().splitlines() or [""])[0][:300]
        what = f"{self._doing}: {type(exc).__name__}" + (f": {first}" if first else "")
        self._stop("failed", f"optimizer error: {what}", parent_status="FAILED")
        self.progress.error(
            f"{what} (traceback in {self.run_dir / LOG_FILE}); "
            f"{self.record.used_budget()}/{self.budget} evaluations kept; "
            f"resume with: python -m allibot resume={self.run_dir}"
        )

    def _log_traceback(self) -> None:
        with open(self.run_dir / LOG_FILE, "a") as log:
            log.write(traceback.format_exc())


def run_optimize(
    cfg: DictConfig, run_dir: Path, sweep: str | None = None, progress: Progress | None = None
) -> dict:
    return Optimization(cfg, run_dir, progress or Progress(), sweep).run()
