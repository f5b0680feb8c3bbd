"""Same parameters, every simulation backend: speed per terrain, slope and body amplitude.

    python benchmarks/cross_backend.py [--repeats 2]

Prints a Markdown table (the one in docs/backends.md) of mean speeds in cm/s, with the
end status when a run did not reach the goal.
"""

from __future__ import annotations

import argparse

from allibot.config import load_config
from allibot.core.interfaces import EpisodeStatus
from allibot.env.experiment import Experiment

CASES = [
    ("rough, -5°", ["slope=-5"]),
    ("rough, 0°", []),
    ("rough, +5°", ["slope=5"]),
    ("slip, 0°", ["terrain=slip"]),
    ("rough, 0°, A_B = 15", ["gait.params.A_B=15"]),
    ("rough, 0°, A_B = 30", ["gait.params.A_B=30"]),
]
BACKENDS = ("mujoco", "pybullet")


def cell(overrides: list[str], backend: str, repeats: int) -> str:
    exp = Experiment.of(load_config([f"backend={backend}", *overrides]))
    point = exp.evaluate_point(exp.baseline_params, repeats, point=0)
    exp.close()
    statuses = {e.status for e in point.episodes}
    mean = point.mean_speed_cm_s
    text = "-" if mean is None else f"{mean:.2f}"
    return text if statuses == {EpisodeStatus.REACHED} else f"{text} ({', '.join(sorted(statuses))})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    print("| case | " + " | ".join(f"{b} (cm/s)" for b in BACKENDS) + " |")
    print("|---|" + "---|" * len(BACKENDS))
    for label, overrides in CASES:
        print(f"| {label} | " + " | ".join(cell(overrides, b, args.repeats) for b in BACKENDS) + " |", flush=True)


if __name__ == "__main__":
    main()
