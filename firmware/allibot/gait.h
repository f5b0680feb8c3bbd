// Alli-bot gaits and PD steering, the firmware's copy of allibot/gait/ and
// allibot/control/guidance.py. Plain C++ (no Arduino headers) so the host tests compile
// it with g++ and check it against the Python at the same times and parameters
// (tests/test_firmware_parity.py, within 0.1 degree).
//
// Joint order: body head, torso, tail 2, tail 1; hips legs 1-4; knees legs 1-4
// (1 front-left, 2 front-right, 3 rear-left, 4 rear-right). Degrees and seconds.
#pragma once
#include <math.h>

namespace allibot {

const float kPi = 3.14159265358979f;
const int kJoints = 12;

struct GaitParams {
  float A_H, A_K, A_B, T, phase_lag, body_phase, tuck_hip, tuck_knee;
};

// Normalised cycloid s(tau) = tau - sin(2 pi tau) / (2 pi), tau clamped to [0, 1].
inline float cycloid(float tau) {
  if (tau < 0.0f) tau = 0.0f;
  if (tau > 1.0f) tau = 1.0f;
  return tau - sinf(2.0f * kPi * tau) / (2.0f * kPi);
}

// Hip 1 and 2 curve in [-1, 1] at cycle fraction u in [0, 1).
inline float hip_stroke(float u) {
  if (u < 1.0f / 6.0f) return 2.0f * cycloid(6.0f * u) - 1.0f;
  if (u < 0.5f) return 1.0f;
  if (u < 2.0f / 3.0f) return 2.0f * (1.0f - cycloid(6.0f * (u - 0.5f))) - 1.0f;
  return -1.0f;
}

// Knee 1 lift in [0, 1] (0 = foot down) at cycle fraction u.
inline float knee_lift(float u) {
  if (u < 0.25f) return 0.0f;
  if (u < 5.0f / 12.0f) return cycloid(6.0f * (u - 0.25f));
  if (u < 0.75f) return 1.0f;
  if (u < 11.0f / 12.0f) return 1.0f - cycloid(6.0f * (u - 0.75f));
  return 0.0f;
}

inline float cycle_fraction(float t, float period) {
  float phase = fmodf(t, period);
  if (phase < 0.0f) phase += period;
  return phase / period;
}

// Eq. 5 without the offset: A_B sin(2 pi (t/T + phase) + 2 pi lag (i - 1)).
inline void body_wave(float t, float amplitude, float period, float lag, float phase, float out[4]) {
  for (int i = 0; i < 4; ++i) {
    out[i] = amplitude * sinf(2.0f * kPi * (t / period + phase) + 2.0f * kPi * lag * i);
  }
}

inline void trot(float t, const GaitParams& p, float gamma_body, float gamma_leg, float out[kJoints]) {
  const float u = cycle_fraction(t, p.T);
  const float h = p.A_H * hip_stroke(u);
  const float lift = knee_lift(u);
  body_wave(t, p.A_B, p.T, p.phase_lag, p.body_phase, out);
  for (int i = 0; i < 4; ++i) out[i] += gamma_body;
  out[4] = h + gamma_leg;
  out[5] = h + gamma_leg;
  out[6] = -h + gamma_leg;
  out[7] = -h + gamma_leg;
  out[8] = p.A_K * lift;
  out[9] = -p.A_K * (1.0f - lift);
  out[10] = p.A_K * (1.0f - lift);
  out[11] = -p.A_K * lift;
}

inline void anguilliform(float t, const GaitParams& p, float gamma_body, float out[kJoints]) {
  body_wave(t, p.A_B, p.T, -p.phase_lag, 0.0f, out);  // wave runs head to tail
  for (int i = 0; i < 4; ++i) out[i] += gamma_body;
  const float side[4] = {1.0f, -1.0f, 1.0f, -1.0f};
  for (int i = 0; i < 4; ++i) {
    out[4 + i] = p.tuck_hip * side[i];
    out[8 + i] = p.tuck_knee * side[i];
  }
}

// Bounded odd saturation (A_max - A) tanh(k u / 2), the intent of eqs. 9-10.
inline float saturate(float u, float bound, float slope) {
  return (bound > 0.0f ? bound : 0.0f) * tanhf(slope * u / 2.0f);
}

inline float wrap_degrees(float angle) {
  float a = fmodf(angle + 180.0f, 360.0f);
  if (a < 0.0f) a += 360.0f;
  return a - 180.0f;
}

// PD on the error angle (deg) into the body and leg offsets, each saturated to its margin:
// guidance.PDSteering, updated once per error angle received.
struct PDSteering {
  float kp_body, kd_body, kp_leg, kd_leg, saturation_slope, body_margin, leg_margin;
  float body, leg;  // the offsets (deg) the gait uses until the next update
  bool has_previous;
  float previous_error;

  void reset() {
    has_previous = false;
    body = leg = 0.0f;
  }

  // ``dt`` s since the previous error angle; not positive: no rate this time.
  void update(float error_deg, float dt) {
    // A wrap across +-180 deg is not a real rate: take the shortest change.
    float rate = has_previous && dt > 0.0f ? wrap_degrees(error_deg - previous_error) / dt : 0.0f;
    has_previous = true;
    previous_error = error_deg;
    body = saturate(kp_body * error_deg + kd_body * rate, body_margin, saturation_slope);
    leg = saturate(kp_leg * error_deg + kd_leg * rate, leg_margin, saturation_slope);
  }
};

}  // namespace allibot
