"""The emulated hardware suite, this checkout against another, side by side.

    python benchmarks/bench_hardware_suite.py --before DIR [--rounds 1] [--tests tests/test_hardware.py]

Runs ``python -m pytest <tests>`` (its default options: both workers; ``--tests`` is split as a
shell splits it, so ``--tests "tests/test_hardware.py -k 'not killed_after'"`` leaves out the
tests the other checkout does not have; ``--tests "tests/test_hardware.py --dist loadfile"`` runs
each checkout's module on one worker, where this checkout's default splits it by emulator over
both, tests/xdist_scopes.py) from this checkout and
from ``--before`` (for example ``git worktree add /tmp/before 01ca981``), alternating them
``--rounds`` times so that a change in the machine's load falls on both, and prints each
run's wall time, its pass count and the ratio before/this of the fastest rounds. A round
with a failed test is reported with its failures, and its time is not counted.
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

from bench_parallel import ROOT, allibot_env


def suite(source: Path, tests: str) -> tuple[float | None, str]:
    """Wall s of ``pytest tests`` run from ``source`` (None if a test failed), and pytest's summary."""
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *shlex.split(tests)],
        cwd=source,
        env=allibot_env(source),
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    summary = next(
        (line for line in reversed(out.stdout.splitlines()) if re.search(r"\d+ (passed|failed)", line)), ""
    )
    failed = [line for line in out.stdout.splitlines() if line.startswith("FAILED ")]
    return (None if out.returncode else wall), "; ".join([summary.strip("= "), *failed])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="the other checkout")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--tests", default="tests/test_hardware.py")
    args = parser.parse_args()
    times: dict[str, list[float]] = {"before": [], "this": []}  # green rounds only
    for round_ in range(1, args.rounds + 1):
        for name, source in (("before", args.before.resolve()), ("this", ROOT)):
            wall, summary = suite(source, args.tests)
            if wall is not None:
                times[name].append(wall)
            shown = "red" if wall is None else f"{wall:.1f} s"
            print(f"round {round_} {name:6s} {shown:>8s}  ({summary})  {source}", flush=True)
    if times["before"] and times["this"]:
        before, this = min(times["before"]), min(times["this"])
        print(f"fastest green: before {before:.1f} s, this {this:.1f} s: {before / this:.2f}x faster")


if __name__ == "__main__":
    main()
