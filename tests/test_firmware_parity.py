"""The firmware's gait header, compiled on the host with g++, agrees with the Python gaits (0.1°)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from allibot.control.guidance import PDSteering, saturate
from allibot.gait import SteeringOffsets
from allibot.gait.anguilliform import AnguilliformGait
from allibot.gait.trot import TrotGait
from tests.firmware_build import compile_harness


@pytest.fixture(scope="module")
def harness(tmp_path_factory) -> Path:
    return compile_harness("gait_parity", tmp_path_factory.mktemp("firmware"))


def random_cases(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        params = {
            "A_H": rng.uniform(0, 45),
            "A_K": rng.uniform(0, 45),
            "A_B": rng.uniform(0, 40),
            "T": rng.uniform(1.0, 8.0),
            "phase_lag": rng.uniform(-0.5, 0.5),
            "body_phase": rng.uniform(-1, 1),
            "tuck_hip": rng.uniform(0, 45),
            "tuck_knee": rng.uniform(0, 45),
        }
        yield rng.uniform(0, 60), params, rng.uniform(-10, 10), rng.uniform(-10, 10)


def test_trot_and_anguilliform_match_the_python_within_a_tenth_of_a_degree(harness):
    cases = list(random_cases(400, 0))
    lines, expected = [], []
    for gait_id, gait in ((0, TrotGait()), (1, AnguilliformGait())):
        for t, p, gb, gl in cases:
            keys = ("A_H", "A_K", "A_B", "T", "phase_lag", "body_phase", "tuck_hip", "tuck_knee")
            lines.append(f"{gait_id} {t:.6f} " + " ".join(f"{p[k]:.6f}" for k in keys) + f" {gb:.6f} {gl:.6f}")
            offsets = SteeringOffsets(body=gb, leg=gl if gait_id == 0 else 0.0)
            expected.append(gait.targets(t, {k: float(f"{v:.6f}") for k, v in p.items()}, offsets).as_degrees())
    out = subprocess.run(
        [str(harness)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True
    ).stdout
    got = np.array([[float(v) for v in line.split()] for line in out.splitlines()])
    assert got.shape == (len(lines), 12)
    assert np.max(np.abs(got - np.array(expected))) < 0.1


def test_saturation_matches(harness):
    values = [(u, b, 0.1) for u in (-300.0, -20.0, -1.0, 0.0, 2.5, 40.0) for b in (0.0, 5.0, 15.0)]
    out = subprocess.run(
        [str(harness)],
        input="".join(f"sat {u} {b} {k}\n" for u, b, k in values),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    got = [float(v) for v in out.split()]
    assert np.allclose(got, [saturate(u, b, k) for u, b, k in values], atol=1e-4)


def test_pd_steering_matches_the_python_guidance_including_the_rate_and_the_wrap(harness):
    rng = np.random.default_rng(1)
    lines, expected = [], []
    for _ in range(40):
        gains = rng.uniform(0, 2, 4).round(4)
        slope, body_margin, leg_margin = (*rng.uniform(0.02, 0.5, 1).round(4), *rng.uniform(0, 30, 2).round(4))
        errors = rng.uniform(-179, 179, 25).round(3)  # jumps across +-180 deg included
        dts = rng.uniform(0.01, 0.05, 25).round(4)
        dts[::7] = 0.0  # the same camera stamp twice: no rate
        python = PDSteering(gains[0], gains[1], gains[2], gains[3], slope, body_margin, leg_margin)
        for error, dt in zip(errors, dts, strict=True):
            offsets = python.update(np.radians(error), dt)
            expected.append((offsets.body, offsets.leg))
        values = " ".join(f"{v}" for v in (*gains, slope, body_margin, leg_margin))
        lines.append(
            f"pd {values} {len(errors)} " + " ".join(f"{e} {d}" for e, d in zip(errors, dts, strict=True))
        )
    out = subprocess.run(
        [str(harness)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True
    ).stdout
    got = np.array([[float(v) for v in line.split()] for line in out.splitlines()])
    assert got.shape == (len(expected), 2)
    assert np.max(np.abs(got - np.array(expected))) < 1e-3  # degrees
    assert np.ptp(got[:, 0]) > 1.0  # the cases steer, not only sit at zero
