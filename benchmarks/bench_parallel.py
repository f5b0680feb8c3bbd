"""Both cores: the default optimization on one and two workers, and the slope study's parallel speed-up.

    python benchmarks/bench_parallel.py [--budget 4] [--jobs 2] [--before DIR] [--skip-sweep]

In one run, each in a fresh folder:

- ``python -m allibot`` (the thesis's default optimization: K_E 15, 3 repeats, MuJoCo) with
  ``optimizer.workers=1`` (one episode at a time) and ``optimizer.workers=2``, wall time from
  launch to exit, and their ratio; with ``--before DIR`` also the same command run from
  another checkout (e.g. ``git worktree add /tmp/before <commit>``), the figure to beat;
- ``experiment=slope_study`` (11 slopes, one seed, a small budget) with Hydra's basic
  launcher and with ``hydra/launcher=joblib``, wall times and their ratio.

Figures, not assertions: compare ratios within one run, on a machine nothing else is using.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed_allibot(folder: Path, args: list[str], source: Path = ROOT) -> float:
    """Wall time of ``python -m allibot args`` in ``folder``, the package taken from ``source``."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(source), str(source / "plugins")])}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "allibot", *args], cwd=folder, check=True, capture_output=True, env=env)
    return time.perf_counter() - start


def default_optimization(workers: int | None, source: Path = ROOT) -> float:
    with tempfile.TemporaryDirectory() as folder:
        return timed_allibot(Path(folder), [] if workers is None else [f"optimizer.workers={workers}"], source)


def sweep(launcher: list[str], budget: int) -> float:
    args = [
        "-m",
        "experiment=slope_study",
        "hydra.sweeper.params.seed='0'",
        f"optimizer.max_evaluations={budget}",
        "optimizer.repeats=1",
        *launcher,
    ]
    with tempfile.TemporaryDirectory() as folder:
        return timed_allibot(Path(folder), args)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--before", type=Path, help="another checkout whose default optimization to time too")
    parser.add_argument("--skip-sweep", action="store_true", help="only the default optimization")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores")
    print("default optimization (python -m allibot: K_E 15, 3 repeats, MuJoCo), launch to exit")
    before = default_optimization(None, args.before.resolve()) if args.before else None
    one = default_optimization(1)
    two = default_optimization(2)
    if before is not None:
        print(f"  before ({args.before}): {before:7.1f} s")
    print(f"  workers=1            : {one:7.1f} s" + (f"  ({one / before:.2f} of before)" if before else ""))
    print(f"  workers=2            : {two:7.1f} s" + (f"  ({two / before:.2f} of before)" if before else ""))
    print(f"  workers 1 / 2        : {one / two:7.2f}x")
    if args.skip_sweep:
        return
    basic = sweep([], args.budget)
    parallel = sweep(["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.jobs}"], args.budget)
    print(f"slope study, 11 jobs, K_E={args.budget}, 1 repeat")
    print(f"  basic launcher       : {basic:7.1f} s")
    print(f"  joblib ({args.jobs} jobs)      : {parallel:7.1f} s")
    print(f"  speed-up             : {basic / parallel:7.2f}x")


if __name__ == "__main__":
    main()
