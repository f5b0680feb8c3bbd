"""Both cores: the default optimization on one to three workers, and the slope study's parallel speed-up.

    python benchmarks/bench_parallel.py [--budget 4] [--repeats 1] [--jobs 2] [--seeds 1] [--before DIR]
        [--rounds 1] [--skip-sweep] [--ceiling]

In one run, each in a fresh folder:

- ``python -m allibot`` (the thesis's default optimization: K_E 15, 3 repeats, MuJoCo) with
  ``optimizer.workers=1`` (one episode at a time), 2 and 3 (the default, ``workers=0``, on 2
  cores), wall time from launch to exit, and their ratios; with ``--before DIR`` also the
  same command run from another checkout (e.g. ``git worktree add /tmp/before <commit>``),
  the figure to beat;
- ``experiment=slope_study`` (11 slopes, ``--seeds`` seeds: 1 by default, the preset's 2; a
  small budget; ``--budget 15 --repeats 3 --seeds 2`` is the preset itself) with Hydra's basic
  launcher (as it runs, and with ``optimizer.workers=1``: one core, the baseline a launcher's
  gain is counted from) and with ``hydra/launcher=joblib``, wall times and their ratios, and
  the most the jobs' number allows on ``--jobs`` workers (11 jobs on 2: 6 rounds, 11/6 = 1.83x);
- with ``--ceiling``, the same basic-launcher sweep twice at once, two processes: what two
  such streams of work gain on this machine with no launcher at all (2 x one alone / both).

Each figure comes with the CPU time the processes took, which the rest of the machine's load
changes far less than their wall time. Figures, not assertions: compare ratios within one
run, on a machine nothing else is using.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Timing:
    wall_s: float
    cpu_s: float  # user + system of the process and its children: what the work cost, whatever else runs

    def __str__(self) -> str:
        return f"{self.wall_s:7.1f} s wall, {self.cpu_s:6.1f} s CPU ({self.cpu_s / self.wall_s:4.0%} of a core)"


def fastest(timings: list[Timing]) -> Timing:
    """The least disturbed run: others' load only ever adds time."""
    return min(timings, key=lambda t: t.wall_s)


def children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def allibot_env(source: Path) -> dict[str, str]:
    """The environment that runs the package (and its Hydra plugins) from ``source``."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(source), str(source / "plugins")])}


def timed_allibot(folder: Path, args: list[str], source: Path = ROOT) -> Timing:
    """``python -m allibot args`` in ``folder``, the package taken from ``source``."""
    cpu, start = children_cpu_s(), time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "allibot", *args],
        cwd=folder,
        check=True,
        capture_output=True,
        env=allibot_env(source),
    )
    return Timing(time.perf_counter() - start, children_cpu_s() - cpu)


def default_optimization(workers: int | None, source: Path = ROOT) -> Timing:
    with tempfile.TemporaryDirectory() as folder:
        return timed_allibot(Path(folder), [] if workers is None else [f"optimizer.workers={workers}"], source)


def sweep_args(launcher: list[str], budget: int, repeats: int, seeds: int) -> list[str]:
    return [
        "-m",
        "experiment=slope_study",
        f"hydra.sweeper.params.seed='{','.join(str(s) for s in range(seeds))}'",
        f"optimizer.max_evaluations={budget}",
        f"optimizer.repeats={repeats}",
        *launcher,
    ]


def sweep(launcher: list[str], budget: int, repeats: int, seeds: int) -> Timing:
    with tempfile.TemporaryDirectory() as folder:
        return timed_allibot(Path(folder), sweep_args(launcher, budget, repeats, seeds))


def two_sweeps_at_once(budget: int, repeats: int, seeds: int) -> Timing:
    """The basic-launcher sweep twice, started together, each in its own folder and process."""
    with tempfile.TemporaryDirectory() as first, tempfile.TemporaryDirectory() as second:
        cpu, start = children_cpu_s(), time.perf_counter()
        command = [sys.executable, "-m", "allibot", *sweep_args([], budget, repeats, seeds)]
        logs = [open(Path(f) / "sweep.log", "w") for f in (first, second)]  # noqa: SIM115 - closed below
        runs = [
            subprocess.Popen(command, cwd=f, stdout=log, stderr=log, env=allibot_env(ROOT))
            for f, log in zip((first, second), logs, strict=True)
        ]
        codes = [run.wait() for run in runs]
        for log in logs:
            log.close()
        if any(codes):
            raise SystemExit("a sweep of the ceiling failed:\n" + (Path(first) / "sweep.log").read_text()[-2000:])
        return Timing(time.perf_counter() - start, children_cpu_s() - cpu)


WORKER_COUNTS = (1, 2, 3)  # optimizer.workers timed; 3 is the default (workers=0) on 2 cores


def report_default(rounds_wanted: int, before_checkout: Path | None) -> None:
    print("default optimization (python -m allibot: K_E 15, 3 repeats, MuJoCo), launch to exit")
    rounds: dict[str, list[Timing]] = {"before": [], **{f"workers={w}": [] for w in WORKER_COUNTS}}
    for _ in range(rounds_wanted):  # interleaved, so that a burst of load elsewhere hits each alike
        if before_checkout:
            rounds["before"].append(default_optimization(None, before_checkout.resolve()))
        for workers in WORKER_COUNTS:
            rounds[f"workers={workers}"].append(default_optimization(workers))
    if rounds_wanted > 1:
        walls = "; ".join(f"{k} " + ", ".join(f"{t.wall_s:.1f}" for t in v) for k, v in rounds.items() if v)
        print(f"  fastest of {rounds_wanted} interleaved rounds (wall s: {walls})")
    before = fastest(rounds["before"]) if rounds["before"] else None
    if before is not None:
        print(f"  before ({before_checkout}): {before}")
    best = {workers: fastest(rounds[f"workers={workers}"]) for workers in WORKER_COUNTS}
    for workers, run in best.items():
        name = f"workers={workers}"
        print(f"  {name:21s}: {run}" + (f"; {run.wall_s / before.wall_s:.2f} of before's wall" if before else ""))
    for workers in WORKER_COUNTS[1:]:
        print(f"  workers 1 / {workers}        : {best[1].wall_s / best[workers].wall_s:7.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=4, help="the slope study's K_E")
    parser.add_argument("--repeats", type=int, default=1, help="the slope study's runs per point")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--before", type=Path, help="another checkout whose default optimization to time too")
    parser.add_argument("--seeds", type=int, default=1, help="slope-study seeds: 11 jobs each")
    parser.add_argument("--skip-sweep", action="store_true", help="only the default optimization")
    parser.add_argument("--ceiling", action="store_true", help="also the basic sweep twice at once")
    parser.add_argument("--rounds", type=int, default=1, help="runs of each kind, interleaved (0: none)")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores")
    if args.rounds:
        report_default(args.rounds, args.before)
    if args.skip_sweep:
        return
    jobs = 11 * args.seeds
    study = (args.budget, args.repeats, args.seeds)
    basic = sweep([], *study)
    # The basic launcher's one job at a time runs its repeats on every core (workers=0); on one
    # worker it is the one-core baseline a launcher's gain is counted from (the same with 1 repeat).
    one_core = sweep(["optimizer.workers=1"], *study) if args.repeats > 1 else basic
    parallel = sweep(["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.jobs}"], *study)
    print(f"slope study, {jobs} jobs, K_E={args.budget}, {args.repeats} repeat(s)")
    print(f"  basic launcher       : {basic}")
    if one_core is not basic:
        print(f"  basic, workers=1     : {one_core}")
    print(f"  joblib ({args.jobs} jobs)      : {parallel}")
    print(f"  speed-up             : {basic.wall_s / parallel.wall_s:7.2f}x of basic")
    if one_core is not basic:
        print(f"                       : {one_core.wall_s / parallel.wall_s:7.2f}x of basic on one worker")
    rounds = -(-jobs // args.jobs)
    print(f"  jobs allow at most   : {jobs / rounds:7.2f}x ({jobs} jobs in {rounds} rounds of {args.jobs})")
    if args.ceiling:
        both = two_sweeps_at_once(*study)
        print(f"  two basic at once    : {both}")
        print(f"  ceiling (2 x one / both): {2 * basic.wall_s / both.wall_s:4.2f}x")


if __name__ == "__main__":
    main()
