// Host harness for the parity test: each input line is
//   gait t A_H A_K A_B T phase_lag body_phase tuck_hip tuck_knee gamma_body gamma_leg
// (gait 0 = trot, 1 = anguilliform); each output line the 12 joint targets in degrees,
// or for "sat u bound slope" the saturated value, or for
//   pd kp_body kd_body kp_leg kd_leg slope body_margin leg_margin n  error_deg dt (n pairs)
// the body and leg offsets after each of the n updates of one PD steering.
#include <cstdio>
#include <cstring>

#include "../allibot/gait.h"

int main() {
  char kind[8];
  while (std::scanf("%7s", kind) == 1) {
    if (std::strcmp(kind, "sat") == 0) {
      float u, bound, slope;
      if (std::scanf("%f %f %f", &u, &bound, &slope) != 3) return 1;
      std::printf("%.6f\n", allibot::saturate(u, bound, slope));
      continue;
    }
    if (std::strcmp(kind, "pd") == 0) {
      allibot::PDSteering pd;
      int n;
      if (std::scanf("%f %f %f %f %f %f %f %d", &pd.kp_body, &pd.kd_body, &pd.kp_leg, &pd.kd_leg,
                     &pd.saturation_slope, &pd.body_margin, &pd.leg_margin, &n) != 8) {
        return 1;
      }
      pd.reset();
      for (int i = 0; i < n; ++i) {
        float error, dt;
        if (std::scanf("%f %f", &error, &dt) != 2) return 1;
        pd.update(error, dt);
        std::printf("%.6f %.6f\n", pd.body, pd.leg);
      }
      continue;
    }
    allibot::GaitParams p;
    float t, gb, gl;
    if (std::scanf("%f %f %f %f %f %f %f %f %f %f %f", &t, &p.A_H, &p.A_K, &p.A_B, &p.T, &p.phase_lag,
                   &p.body_phase, &p.tuck_hip, &p.tuck_knee, &gb, &gl) != 11) {
      return 1;
    }
    float out[allibot::kJoints];
    if (std::strcmp(kind, "0") == 0) {
      allibot::trot(t, p, gb, gl, out);
    } else {
      allibot::anguilliform(t, p, gb, out);
    }
    for (int i = 0; i < allibot::kJoints; ++i) std::printf("%.6f%c", out[i], i + 1 < allibot::kJoints ? ' ' : '\n');
  }
  return 0;
}
