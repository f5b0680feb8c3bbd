"""``mode=calibrate``: fit physical config keys so the simulator predicts what the robot measured.

The measured points (``calibrate.data``: a run dir, a ``result.json`` or a CSV, see
``measurements``) are each simulated where they ran, with the run's own
``optimizer.repeats`` and the seeds ``mode=evaluate`` uses, so ``mode=evaluate
calibration=<calibrated.yaml>`` at a measured point reproduces its ``after`` prediction.
The keys ``calibrate.fit`` names (default: all of ``calibrate.parameters``, each
``key: [low, high]``) are fitted by Bayesian optimization (Ax's default generation
strategy; ``calibrate.evaluations`` fits, ``calibrate.seed_points`` of them Sobol; the
model's own values tried first) on the mean squared log-speed error
``mean((ln max(predicted, 0.1) − ln max(measured, 0.1))²)``: a relative error, so a slow
terrain counts as much as a fast one. The simulations are deterministic for their seeds,
so the lowest error seen is the fit.

Writes in the run dir: ``calibrated.yaml`` (the fitted keys), ``calibration.json``
(``docs/calibration.md``) and ``calibration.png`` (predicted against measured), and
tracks them as an MLflow run tagged ``mode=calibrate`` and with the data's run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from allibot.config.compose import compose_config
from allibot.errors import ConfigError
from allibot.experiment import Experiment
from allibot.progress import Progress
from allibot.results import write_json_atomic
from allibot.sim2real.measurements import Measurement, load_measurements

CALIBRATED_FILE = "calibrated.yaml"
CALIBRATION_FILE = "calibration.json"
PLOT_FILE = "calibration.png"
SPEED_FLOOR_CM_S = 0.1  # below this a speed counts as this in the log error (a stalled gait is not −∞)
OBJECTIVE = "msle"


@dataclass
class Scores:
    """How well predictions match measurements."""

    median_abs_rel_error: float | None  # median |predicted − measured| / measured
    spearman: float | None  # rank correlation; None with fewer than 3 points or a constant side
    msle: float | None  # the fitted loss: mean squared log-speed error
    points: int = 0


def score(measured: list[float], predicted: list[float]) -> Scores:
    if not measured:
        return Scores(None, None, None, 0)
    m, p = np.asarray(measured, float), np.asarray(predicted, float)
    rel = np.abs(p - m) / np.maximum(m, SPEED_FLOOR_CM_S)
    spearman = None
    if len(m) >= 3 and np.ptp(m) > 0 and np.ptp(p) > 0:
        from scipy.stats import spearmanr

        spearman = float(spearmanr(m, p).statistic)
    return Scores(float(np.median(rel)), spearman, msle(measured, predicted), len(m))


def msle(measured: list[float], predicted: list[float]) -> float:
    m = np.log(np.maximum(np.asarray(measured, float), SPEED_FLOOR_CM_S))
    p = np.log(np.maximum(np.asarray(predicted, float), SPEED_FLOOR_CM_S))
    return float(np.mean((p - m) ** 2))


class Simulator:
    """The configured simulator, asked to predict measured points for given key values."""

    def __init__(self, cfg: DictConfig) -> None:
        self.cfg = cfg
        self.repeats = int(cfg.optimizer.repeats)

    def check(self, points: list[Measurement]) -> None:
        """Every point names only parameters its gait has (one line naming the first that does not)."""
        from hydra.utils import get_class

        for point in points:
            gait = self.config_for({}, point).gait
            allowed = get_class(gait.pattern._target_).param_names
            if unknown := [name for name in point.params if name not in allowed]:
                raise ConfigError(
                    f"calibrate.data: {point.source}: '{unknown[0]}' is not a {gait.name} parameter; "
                    f"allowed: {', '.join(allowed)}"
                )

    def config_for(self, values: Mapping[str, float], point: Measurement) -> DictConfig:
        """The run's config, moved to where the point ran, with ``values`` set."""
        cfg = self.cfg.copy()
        groups = {"terrain": point.terrain, "gait": point.gait}
        if any(groups.values()):
            composed = compose_config([f"{group}={name}" for group, name in groups.items() if name])
            for group, name in groups.items():
                if name:
                    cfg[group] = composed[group]
        if point.slope_deg is not None:
            cfg.slope = float(point.slope_deg)
        for key, value in values.items():
            OmegaConf.update(cfg, key, float(value), merge=False)
        return cfg

    def predict(self, values: Mapping[str, float], points: list[Measurement]) -> list[float]:
        """Mean simulated speed of each point (0 for a point whose runs failed), in order."""
        predictions: dict[int, float] = {}
        by_place: dict[tuple, list[int]] = {}
        for i, point in enumerate(points):
            by_place.setdefault(point.context, []).append(i)
        for indices in by_place.values():  # one engine per place: its model is built once
            experiment = Experiment(self.config_for(values, points[indices[0]]))
            try:
                for i in indices:
                    params = experiment.params_with(points[i].params)
                    mean = experiment.evaluate_point(params, self.repeats, point=0).mean_speed_cm_s
                    predictions[i] = 0.0 if mean is None else mean
            finally:
                experiment.close()
        return [predictions[i] for i in range(len(points))]


def held_out_indices(n: int, hold_out: float, seed: int) -> list[int]:
    """Which of ``n`` points are kept out of the fit: ``hold_out`` of them (≥ 1) or that fraction (< 1)."""
    count = int(hold_out) if hold_out >= 1 else int(round(hold_out * n))
    count = min(count, n - 1)  # at least one point to fit
    if count <= 0:
        return []
    return sorted(np.random.default_rng(seed).permutation(n)[:count].tolist())


def run_calibrate(cfg: DictConfig, run_dir: Path, progress: Progress | None = None) -> dict:
    from ax.api.client import Client
    from ax.api.configs import RangeParameterConfig

    from allibot.optim.ax_loop import quiet_ax
    from allibot.tracking.mlflow_tracker import MlflowTracker
    from allibot.tracking.plots import calibration_plot
    from allibot.tracking.store import resolve_uri

    progress = progress or Progress()
    cal = cfg.calibrate
    points, data_run = load_measurements(str(cal.data))  # bad data stops here, before anything is written
    simulator = Simulator(cfg)
    simulator.check(points)
    tracker = MlflowTracker(resolve_uri(cfg.tracking.uri), cfg.tracking.experiment)
    held = held_out_indices(len(points), float(cal.hold_out), int(cfg.seed))
    fit = [p for i, p in enumerate(points) if i not in held]
    out = [points[i] for i in held]
    keys = list(cal.fit) if cal.fit else list(cal.parameters)
    bounds = {k: (float(cal.parameters[k][0]), float(cal.parameters[k][1])) for k in keys}
    nominal = {k: float(OmegaConf.select(cfg, k)) for k in keys}
    run_dir.mkdir(parents=True, exist_ok=True)
    tags = {"mode": "calibrate", "backend": cfg.backend.name, "robot": cfg.robot.name, "data": str(cal.data)}
    if data_run:
        tags["data_run"] = data_run  # the run whose trials were fitted
    tracker.start_parent(
        f"calibrate-{cfg.robot.name}-{cfg.backend.name}",
        tags,
        {**{f"calibrate.{k}": list(b) for k, b in bounds.items()}, "points": len(fit), "held_out": len(out)},
    )
    progress.log(
        f"calibrate {', '.join(keys)} on {len(fit)} measured point(s)"
        + (f" ({len(out)} held out)" if out else "")
        + f" from {cal.data}: {cal.evaluations} fits, {cfg.backend.name}, {simulator.repeats} run(s) a point"
    )
    measured = [p.speed_cm_s for p in fit]
    before = simulator.predict(nominal, fit)
    progress.log(f"the model as configured: msle {msle(measured, before):.4f}")

    quiet_ax()
    names = {k: f"x{i}" for i, k in enumerate(keys)}  # Ax parameter names may not hold dots
    client = Client(random_seed=int(cfg.seed))
    client.configure_experiment(
        parameters=[RangeParameterConfig(name=names[k], parameter_type="float", bounds=bounds[k]) for k in keys],
        name="allibot-calibrate",
    )
    client.configure_optimization(objective=f"-{OBJECTIVE}")
    client.configure_generation_strategy(
        initialization_budget=int(cal.seed_points), initialization_random_seed=int(cfg.seed)
    )
    trials: list[dict] = []
    best_values, best_predictions, best_loss = nominal, before, msle(measured, before)
    if all(bounds[k][0] <= nominal[k] <= bounds[k][1] for k in keys):  # the model itself is a data point
        index = client.attach_trial(parameters={names[k]: nominal[k] for k in keys})
        client.complete_trial(trial_index=index, raw_data={OBJECTIVE: (best_loss, 0.0)})
        trials.append({"values": nominal, "msle": best_loss, "source": "configured"})
    for n in range(1, int(cal.evaluations) + 1):
        ((index, chosen),) = client.get_next_trials(max_trials=1).items()
        values = {k: float(chosen[names[k]]) for k in keys}
        predicted = simulator.predict(values, fit)
        loss = msle(measured, predicted)
        client.complete_trial(trial_index=index, raw_data={OBJECTIVE: (loss, 0.0)})
        trials.append({"values": values, "msle": loss, "source": "fit"})
        if loss < best_loss:
            best_values, best_predictions, best_loss = values, predicted, loss
        tracker.log_progress(n, best_loss)
        progress.log(f"fit {n}/{cal.evaluations} {_format(values)}: msle {loss:.4f}; best {best_loss:.4f}")

    held_before = simulator.predict(nominal, out) if out else []
    held_after = simulator.predict(best_values, out) if out else []
    record = {
        "parameters": best_values,
        "configured": nominal,
        "bounds": {k: list(b) for k, b in bounds.items()},
        "data": str(cal.data),
        "data_run": data_run,
        "backend": cfg.backend.name,
        "robot": cfg.robot.name,
        "repeats": simulator.repeats,
        "seed": int(cfg.seed),
        "before": asdict(score(measured, before)),
        "after": asdict(score(measured, best_predictions)),
        "points": [_point(p, b, a, held_out=False) for p, b, a in zip(fit, before, best_predictions, strict=True)]
        + [_point(p, b, a, held_out=True) for p, b, a in zip(out, held_before, held_after, strict=True)],
        "held_out": {
            "before": asdict(score([p.speed_cm_s for p in out], held_before)),
            "after": asdict(score([p.speed_cm_s for p in out], held_after)),
        },
        "trials": trials,
        "mlflow_run_id": tracker.parent_id,
    }
    write_json_atomic(run_dir / CALIBRATION_FILE, record)
    calibrated = run_dir / CALIBRATED_FILE
    calibrated.write_text(
        f"# Fitted by mode=calibrate to {cal.data} ({cfg.robot.name}, {cfg.backend.name}).\n"
        f"# Apply with: python -m allibot calibration={calibrated} ...\n"
        + OmegaConf.to_yaml(OmegaConf.create({k: round(v, 6) for k, v in best_values.items()}))
    )
    plot = calibration_plot(record["points"], run_dir / PLOT_FILE)
    summary = {f"before_{k}": v for k, v in record["before"].items() if k != "points"}
    summary |= {f"after_{k}": v for k, v in record["after"].items() if k != "points"}
    if out:
        summary |= {f"held_out_before_{k}": v for k, v in record["held_out"]["before"].items() if k != "points"}
        summary |= {f"held_out_after_{k}": v for k, v in record["held_out"]["after"].items() if k != "points"}
    tracker.finish_parent(summary, best_values, [run_dir / CALIBRATION_FILE, calibrated, plot])
    progress.log(
        f"calibrated {_format(best_values)}: median |rel. error| {_pct(record['before'])} -> "
        f"{_pct(record['after'])}, Spearman {_rho(record['before'])} -> {_rho(record['after'])}"
        + (
            f"; held out: {_pct(record['held_out']['before'])} -> {_pct(record['held_out']['after'])}"
            if out
            else ""
        )
        + f"; wrote {calibrated}"
    )
    return record


def _point(p: Measurement, before: float, after: float, held_out: bool) -> dict:
    return {
        "params": p.params,
        "terrain": p.terrain,
        "slope_deg": p.slope_deg,
        "gait": p.gait,
        "source": p.source,
        "measured_cm_s": p.speed_cm_s,
        "predicted_before_cm_s": before,
        "predicted_after_cm_s": after,
        "held_out": held_out,
    }


def _format(values: Mapping[str, float]) -> str:
    return ", ".join(f"{k.rsplit('.', 1)[-1]}={v:.3g}" for k, v in values.items())


def _pct(scores: dict) -> str:
    value = scores["median_abs_rel_error"]
    return "-" if value is None else f"{100 * value:.1f}%"


def _rho(scores: dict) -> str:
    value = scores["spearman"]
    return "-" if value is None or math.isnan(value) else f"{value:.2f}"
