"""What the live page's camera costs a run: the default optimization with the page on, its pictures on
(``tracking.live_camera_fps``) and off, side by side.

    python benchmarks/bench_live_camera.py [--rounds 3] [--fps 5] [-- extra overrides]

Both arms serve the page (``tracking.live=true``, a free port, no lingering, no videos); they differ
in the pictures only. They alternate ``--rounds`` times so that a change in the machine's load falls
on both, and the fastest of each arm's rounds is reported (load only ever adds time), with the ratio
pictures/none of the exit times: the camera's cost is that ratio less one.
"""

from __future__ import annotations

import argparse

from bench_parallel import ROOT
from bench_startup import Startup, fastest, timed_run

PAGE = ["tracking.live=true", "tracking.live_port=0", "tracking.live_linger_s=0", "tracking.video=false"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--fps", type=float, default=5.0, help="tracking.live_camera_fps of the pictures arm")
    parser.add_argument("overrides", nargs="*", help="more overrides for both (after --)")
    args = parser.parse_args()
    arms = {"pictures": f"tracking.live_camera_fps={args.fps:g}", "none": "tracking.live_camera_fps=0"}
    runs: dict[str, list[Startup]] = {name: [] for name in arms}
    for k in range(args.rounds):
        for name, key in arms.items():
            runs[name].append(timed_run(ROOT, [*PAGE, key, *args.overrides]))
            print(f"round {k + 1}/{args.rounds} {name:8s}: {runs[name][-1]}", flush=True)
    best = {name: fastest(r) for name, r in runs.items()}
    print(f"\npython -m allibot {' '.join([*PAGE, *args.overrides])}: fastest of {args.rounds}")
    for name, key in arms.items():
        print(f"  {name:8s} ({key}): {best[name]}")
    ratio = best["pictures"].exit_s / best["none"].exit_s
    print(f"  ratio pictures/none, exit: {ratio:.3f} (the camera costs {100 * (ratio - 1):+.1f} %)")


if __name__ == "__main__":
    main()
