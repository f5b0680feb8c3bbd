"""The gait curves of thesis 5.3 as docs/design.md reads them: continuity, period, bounds, pairing, signs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from allibot.gait import SteeringOffsets, cycloid
from allibot.gait.anguilliform import AnguilliformGait
from allibot.gait.trot import TrotGait, hip_stroke, knee_lift

PARAMS = {"A_H": 25.0, "A_K": 20.0, "A_B": 18.0, "T": 4.0, "phase_lag": 0.1, "body_phase": -1 / 12}
NONE = SteeringOffsets()


def sample(gait, params, offsets=NONE, cycles=2.0, n=24001):
    ts = np.linspace(0.0, cycles * params["T"], n)
    return ts, np.array([gait.targets(t, params, offsets).as_degrees() for t in ts])


def test_cycloid_endpoints_and_zero_end_velocity():
    assert cycloid(0.0) == 0.0 and cycloid(1.0) == pytest.approx(1.0)
    assert cycloid(0.5) == pytest.approx(0.5)
    h = 1e-6
    assert (cycloid(h) - cycloid(0)) / h == pytest.approx(0.0, abs=1e-4)
    assert (cycloid(1) - cycloid(1 - h)) / h == pytest.approx(0.0, abs=1e-4)
    taus = np.linspace(0, 1, 1001)
    assert np.all(np.diff([cycloid(t) for t in taus]) >= 0)


def test_trot_curves_are_continuous_including_across_the_period_boundary():
    ts, theta = sample(TrotGait(), PARAMS)
    dt = ts[1] - ts[0]
    # The steepest curve is a cycloid segment of T/6: slope 2·A/(T/6)·2 at its middle.
    max_rate = 2 * 2 * max(PARAMS["A_H"], PARAMS["A_K"]) / (PARAMS["T"] / 6)
    assert np.max(np.abs(np.diff(theta, axis=0))) < 1.05 * max_rate * dt
    for u in (1 / 6, 1 / 4, 5 / 12, 1 / 2, 2 / 3, 3 / 4, 11 / 12):  # every segment boundary
        assert hip_stroke(u - 1e-9) == pytest.approx(hip_stroke(u), abs=1e-6)
        assert knee_lift(u - 1e-9) == pytest.approx(knee_lift(u), abs=1e-6)
    assert hip_stroke(1 - 1e-12) == pytest.approx(hip_stroke(0.0), abs=1e-9)
    assert knee_lift(1 - 1e-12) == pytest.approx(knee_lift(0.0), abs=1e-9)


def test_trot_is_periodic_in_t():
    gait = TrotGait()
    for t in np.linspace(0, PARAMS["T"], 37):
        a = gait.targets(t, PARAMS, NONE).as_degrees()
        b = gait.targets(t + 3 * PARAMS["T"], PARAMS, NONE).as_degrees()
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_trot_stays_within_amplitude_bounds_and_reaches_them():
    offsets = SteeringOffsets(body=3.0, leg=-2.0)
    _, theta = sample(TrotGait(), PARAMS, offsets)
    body, hip, knee = theta[:, :4], theta[:, 4:8], theta[:, 8:]
    assert np.all(np.abs(hip - offsets.leg) <= PARAMS["A_H"] + 1e-9)
    assert np.max(np.abs(hip - offsets.leg)) == pytest.approx(PARAMS["A_H"])
    assert np.all(np.abs(body - offsets.body) <= PARAMS["A_B"] + 1e-9)
    assert np.all(np.abs(knee) <= PARAMS["A_K"] + 1e-9)
    assert np.max(np.abs(knee)) == pytest.approx(PARAMS["A_K"])


def test_knee_signs_left_positive_right_negative():
    _, theta = sample(TrotGait(), PARAMS)
    knee = theta[:, 8:]
    assert np.all(knee[:, [0, 2]] >= 0) and np.all(knee[:, [1, 3]] <= 0)


def test_diagonal_pairs_move_together_as_a_trot():
    ts, theta = sample(TrotGait(), PARAMS, cycles=1.0)
    hip, knee = theta[:, 4:8], theta[:, 8:]
    lift = np.abs(knee) / PARAMS["A_K"]
    # Foot position along the body: a positive hip moves a left foot back, a right foot forward.
    foot_back = hip * np.array([1, -1, 1, -1])
    np.testing.assert_allclose(foot_back[:, 0], foot_back[:, 3], atol=1e-9)
    np.testing.assert_allclose(foot_back[:, 1], foot_back[:, 2], atol=1e-9)
    np.testing.assert_allclose(lift[:, 0], lift[:, 3], atol=1e-9)
    np.testing.assert_allclose(lift[:, 1], lift[:, 2], atol=1e-9)
    np.testing.assert_allclose(lift[:, 0] + lift[:, 1], 1.0, atol=1e-9)
    # Leg 1 strokes backwards with its foot down over [0, T/6), forwards with it up over [T/2, 2T/3).
    u = ts / PARAMS["T"]
    stance, swing = (u > 0.01) & (u < 1 / 6 - 0.01), (u > 0.51) & (u < 2 / 3 - 0.01)
    rate = np.gradient(foot_back[:, 0], ts)
    assert np.all(rate[stance] > 0) and np.all(lift[stance, 0] == 0)
    assert np.all(rate[swing] < 0) and np.all(lift[swing, 0] == 1)


def test_body_wave_is_eq5_with_phase_and_offset():
    gait, t = TrotGait(), 1.3
    body = gait.targets(t, PARAMS, SteeringOffsets(body=2.0)).body
    for i in range(4):
        expected = PARAMS["A_B"] * math.sin(
            2 * math.pi * (t / PARAMS["T"] + PARAMS["body_phase"]) + 2 * math.pi * PARAMS["phase_lag"] * i
        )
        assert body[i] == pytest.approx(expected + 2.0)


def test_steering_offsets_shift_hips_and_body_only():
    gait, t = TrotGait(), 0.7
    plain = gait.targets(t, PARAMS, NONE)
    steered = gait.targets(t, PARAMS, SteeringOffsets(body=4.0, leg=-3.0))
    np.testing.assert_allclose(steered.body - plain.body, 4.0)
    np.testing.assert_allclose(steered.hip - plain.hip, -3.0)
    np.testing.assert_allclose(steered.knee, plain.knee)


def test_anguilliform_tucks_legs_and_sends_a_wave_head_to_tail():
    params = {"A_B": 20.0, "T": 2.0, "phase_lag": 0.25, "tuck_hip": 40.0, "tuck_knee": 30.0}
    gait = AnguilliformGait()
    ts = np.linspace(0, params["T"], 2001)
    body = np.array([gait.targets(t, params, NONE).body for t in ts])
    legs = gait.targets(0.3, params, NONE)
    np.testing.assert_allclose(legs.hip * np.array([1, -1, 1, -1]), 40.0)  # every foot swept back
    np.testing.assert_allclose(legs.knee, [30.0, -30.0, 30.0, -30.0])
    peaks = ts[np.argmax(body, axis=0)]
    delays = np.diff(peaks) % params["T"]  # each joint peaks a quarter period after the one in front
    np.testing.assert_allclose(delays, params["phase_lag"] * params["T"], atol=2e-3)


# Golden values of eqs. 4-6 as docs/design.md (3.3-3.4) reads them, worked by hand at
# instants inside each segment (T = 4 s, A_H = 25°, A_K = 20°, A_B = 20°). The cycloid at
# τ = 1/4 and 3/4 is τ ∓ 1/(2π): a smoothstep (0.15625, 0.84375) or a linear ramp (0.25,
# 0.75) differ from it by more than the tolerance, so a wrong transition profile fails.
GOLDEN_PARAMS = {"A_H": 25.0, "A_K": 20.0, "A_B": 20.0, "T": 4.0, "phase_lag": 0.1, "body_phase": 0.0}
S_QUARTER = 0.25 - 1 / (2 * math.pi)  # s(1/4) = 0.0908451
S_THREE_QUARTERS = 0.75 + 1 / (2 * math.pi)  # s(3/4) = 0.9091549
GOLDEN = [
    # (t in s, hip 1 in deg, knee 1 in deg): T/6 segments start at 0, 2/3 (T/6 = 0.6667 s)
    (4 / 24, 25 * (2 * S_QUARTER - 1), 0.0),  # hip rise at τ = 1/4; knee down
    (3 * 4 / 24, 25 * (2 * S_THREE_QUARTERS - 1), 0.0),  # hip rise at τ = 3/4
    (0.8, 25.0, 0.0),  # hip held at +A_H, knee still down (until T/4 = 1 s)
    (1.0 + 4 / 24, 25.0, 20 * S_QUARTER),  # knee lift [T/4, 5T/12) at τ = 1/4
    (1.0 + 3 * 4 / 24, 25.0, 20 * S_THREE_QUARTERS),  # knee lift at τ = 3/4
    (2.0 + 4 / 24, 25 * (2 * (1 - S_QUARTER) - 1), 20.0),  # hip fall [T/2, 2T/3) at τ = 1/4; knee up
    (3.0 + 3 * 4 / 24, -25.0, 20 * (1 - S_THREE_QUARTERS)),  # knee lowering [3T/4, 11T/12) at τ = 3/4
    (3.9, -25.0, 0.0),  # both home in the last segment
]


@pytest.mark.parametrize("t, hip_1, knee_1", GOLDEN)
def test_trot_matches_golden_values_of_eqs_4_and_6(t, hip_1, knee_1):
    targets = TrotGait().targets(t, GOLDEN_PARAMS, NONE)
    # Leg 1 as computed; hips 3, 4 mirror 1, 2; knees 2, 3 are the complement, right knees negative.
    assert targets.hip == pytest.approx([hip_1, hip_1, -hip_1, -hip_1], abs=1e-9)
    lift = knee_1 / 20.0
    assert targets.knee == pytest.approx([knee_1, -20 * (1 - lift), 20 * (1 - lift), -knee_1], abs=1e-9)


@pytest.mark.parametrize("t", [0.3, 1.7, 3.1])
def test_body_wave_matches_golden_values_of_eq_5(t):
    # θ_Bi = A_B sin(2πt/T + 2πΔφ(i − 1)), i = 1..4, with Δφ = 0.1 and no body phase.
    expected = [20 * math.sin(2 * math.pi * t / 4 + 2 * math.pi * 0.1 * i) for i in range(4)]
    assert TrotGait().targets(t, GOLDEN_PARAMS, NONE).body == pytest.approx(expected, abs=1e-9)
