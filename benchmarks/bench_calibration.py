"""Calibration benchmark: does ``mode=calibrate`` make the simulator predict a stand-in robot it never saw?

    python benchmarks/bench_calibration.py [--fit-points 8] [--held-out 16] [--repeats 3]
        [--evaluations 24] [--stand-ins mujoco,pybullet] [--seed 0]

For each stand-in, the "robot" is a simulator it does not share its physics with:
``mujoco``: ``robot=allibot_lab`` (conf/robot/allibot_lab.yaml: weaker, slower, lagging
servos with a deadband, 15 % more mass, feet at 0.6 of the floor's grip) on MuJoCo;
``pybullet``: the nominal robot on PyBullet (a different contact and servo model that
nobody tuned to MuJoCo's). The model is always the nominal robot on MuJoCo.

The stand-in is measured at ``--fit-points`` scrambled Sobol points of the 5-D trot
(``experiment=gait5d``: A_K, A_B, T, body_phase, phase_lag) with ``--repeats`` runs
each, the model's default keys (``calibrate.parameters``) are fitted to them with
``sim2real.calibration.fit`` (``--evaluations`` fits), then the model before and after
predicts ``--held-out`` other Sobol points the stand-in also ran. Printed per stand-in:
median |relative error| and Spearman rank correlation of the held-out predictions
before and after, the fitted values, and the wall time of the measurements and the fit.

How long on the 2-core development machine: a MuJoCo run takes about 0.3 s, a PyBullet
run about 5 s, so the PyBullet stand-in's 24 × 3 measurements take about 6 min; each fit
simulates 8 × 3 runs (about 8 s): about 4 min per stand-in for 24 fits.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from scipy.stats import qmc

from allibot.config import load_config
from allibot.config.compose import value_at
from allibot.sim2real.calibration import Simulator, fit, score, simulate_share
from allibot.sim2real.measurements import Measurement

STAND_INS = {  # name -> the overrides that make the "robot"
    "mujoco": ["robot=allibot_lab"],
    "pybullet": ["backend=pybullet"],
}
TASK = ["experiment=gait5d"]
FIT_SEED, HELD_OUT_SEED = 11, 12  # two different Sobol sequences: held-out points are new ones


def sobol_points(n: int, search_space: dict, seed: int) -> list[dict[str, float]]:
    names = list(search_space)
    lo, hi = np.array([search_space[k] for k in names], float).T
    unit = qmc.Sobol(len(names), scramble=True, seed=seed).random(n)
    return [dict(zip(names, map(float, lo + u * (hi - lo)), strict=True)) for u in unit]


def measure(overrides: list[str], points: list[dict[str, float]], repeats: int) -> list[Measurement]:
    """The stand-in's mean speed at each point (seeds as ``mode=evaluate``'s)."""
    speeds = simulate_share(load_config([*TASK, *overrides]), points, repeats)
    return [
        Measurement(p, v, runs=repeats, source=f"sobol {k}")
        for k, (p, v) in enumerate(zip(points, speeds, strict=True))
    ]


def error_pct(scores) -> str:
    return "-" if scores.median_abs_rel_error is None else f"{100 * scores.median_abs_rel_error:5.1f} %"


def rho(scores) -> str:
    return "-" if scores.spearman is None else f"{scores.spearman:5.2f}"  # None: too few points to rank


def fmt(scores) -> str:
    return f"median |rel. error| {error_pct(scores)}, Spearman {rho(scores)}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit-points", type=int, default=8)
    parser.add_argument("--held-out", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--evaluations", type=int, default=24)
    parser.add_argument("--seed-points", type=int, default=8)
    parser.add_argument("--stand-ins", default=",".join(STAND_INS), help="comma list: " + ", ".join(STAND_INS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", message=".*balance properties of Sobol.*")  # any count works
    unknown = [s for s in args.stand_ins.split(",") if s not in STAND_INS]
    if unknown:
        parser.error(f"unknown stand-in: {', '.join(unknown)}; allowed: {', '.join(STAND_INS)}")

    model_cfg = load_config([*TASK, f"optimizer.repeats={args.repeats}", f"seed={args.seed}"])
    space = {k: list(v) for k, v in model_cfg.gait.search_space.items()}
    fit_params = sobol_points(args.fit_points, space, FIT_SEED)
    held_params = sobol_points(args.held_out, space, HELD_OUT_SEED)
    bounds = {k: (float(lo), float(hi)) for k, (lo, hi) in model_cfg.calibrate.parameters.items()}
    nominal = {k: float(value_at(model_cfg, k)) for k in bounds}
    model = Simulator(model_cfg)
    print(
        f"model: nominal robot on MuJoCo; 5-D trot; {args.fit_points} fit points, {args.held_out} held out, "
        f"{args.repeats} runs a point, {args.evaluations} fits of {', '.join(bounds)}"
    )
    rows = []
    for name in args.stand_ins.split(","):
        start = time.perf_counter()
        fitted_on = measure(STAND_INS[name], fit_params, args.repeats)
        held = measure(STAND_INS[name], held_params, args.repeats)
        measured_s = time.perf_counter() - start
        start = time.perf_counter()
        result = fit(model, fitted_on, bounds, nominal, args.evaluations, args.seed_points, args.seed)
        truth = [m.speed_cm_s for m in held]
        before = score(truth, model.predict(nominal, held))
        after = score(truth, model.predict(result.values, held))
        fit_s = time.perf_counter() - start
        rows.append((name, before, after, result.values, measured_s, fit_s))
        print(
            f"\nstand-in {name} ({' '.join(STAND_INS[name])}): "
            f"measured in {measured_s:.0f} s, fitted in {fit_s:.0f} s"
        )
        print(
            f"  fit points: {fmt(score([m.speed_cm_s for m in fitted_on], result.before))} -> "
            f"{fmt(score([m.speed_cm_s for m in fitted_on], result.predictions))}"
        )
        print(f"  held out:   before {fmt(before)}")
        print(f"              after  {fmt(after)}")
        print("  fitted: " + ", ".join(f"{k}={v:.3g}" for k, v in result.values.items()))

    print(
        "\n| stand-in | held-out median abs rel. error, before -> after "
        "| Spearman, before -> after | wall (measure + fit) |"
    )
    print("|---|---|---|---|")
    for name, before, after, _, measured_s, fit_s in rows:
        print(
            f"| {name} | {error_pct(before).strip()} -> {error_pct(after).strip()} "
            f"| {rho(before).strip()} -> {rho(after).strip()} | {measured_s:.0f} + {fit_s:.0f} s |"
        )


if __name__ == "__main__":
    main()
