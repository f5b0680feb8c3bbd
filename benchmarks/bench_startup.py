"""What a user waits for: the first line, the baseline's line and the whole default optimization.

    python benchmarks/bench_startup.py [--before DIR] [--rounds 3] [--budget N] [-- extra overrides]

Runs ``python -m allibot`` (the default optimization, or ``optimizer.max_evaluations=N``) in a
fresh folder from this checkout and, with ``--before DIR``, from another checkout (for example
``git worktree add /tmp/before 2ae6ba3``), alternating the two ``--rounds`` times so that a
change in the machine's load falls on both. Each run's progress lines are read as they come,
and three times are taken from the launch: the first line, the baseline's line, and the exit.
The fastest of the rounds is reported (others' load only ever adds time), with the ratio
this/before for each.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from bench_parallel import ROOT, allibot_env


@dataclass(frozen=True)
class Startup:
    first_line_s: float
    baseline_s: float
    exit_s: float

    def __str__(self) -> str:
        return (
            f"first line {self.first_line_s:6.2f} s, baseline {self.baseline_s:6.2f} s, exit {self.exit_s:6.1f} s"
        )


def timed_run(source: Path, args: list[str]) -> Startup:
    """One ``python -m allibot args`` from ``source`` in a fresh folder, its lines timed as they arrive."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        process = subprocess.Popen(
            [sys.executable, "-m", "allibot", *args],
            cwd=folder,
            env=allibot_env(source),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        first = baseline = None
        assert process.stderr is not None
        for line in process.stderr:
            now = time.perf_counter() - start
            if first is None and line.startswith("["):
                first = now
            if baseline is None and "] baseline " in line:
                baseline = now
        if process.wait() != 0 or first is None or baseline is None:
            raise SystemExit(f"bench_startup: python -m allibot {' '.join(args)} failed from {source}")
        return Startup(first, baseline, time.perf_counter() - start)


def fastest(runs: list[Startup]) -> Startup:
    return Startup(*(min(getattr(r, f) for r in runs) for f in ("first_line_s", "baseline_s", "exit_s")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, help="another checkout to race against, side by side")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--budget", type=int, help="optimizer.max_evaluations (default: the default run's)")
    parser.add_argument("overrides", nargs="*", help="more overrides for both (after --)")
    args = parser.parse_args()
    overrides = list(args.overrides) + ([f"optimizer.max_evaluations={args.budget}"] if args.budget else [])
    sources = {"this": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    runs: dict[str, list[Startup]] = {name: [] for name in sources}
    for k in range(args.rounds):
        for name, source in sources.items():
            runs[name].append(timed_run(source, overrides))
            print(f"round {k + 1}/{args.rounds} {name:6s}: {runs[name][-1]}", flush=True)
    best = {name: fastest(r) for name, r in runs.items()}
    print(f"\npython -m allibot {' '.join(overrides)}: fastest of {args.rounds}")
    for name, source in sources.items():
        print(f"  {name:6s} ({source}): {best[name]}")
    if "before" in best:
        this, before = best["this"], best["before"]
        print(
            f"  ratio this/before: first line {this.first_line_s / before.first_line_s:.2f}, "
            f"baseline {this.baseline_s / before.baseline_s:.2f}, exit {this.exit_s / before.exit_s:.2f}"
        )


if __name__ == "__main__":
    main()
