# A stand-in for the physical Alli-bot: the nominal model (allibot.yaml) with the physics a
# real build of it plausibly has, so sim-to-real (mode=calibrate, docs/calibration.md) can be
# tested without hardware: `robot=allibot_lab` on any simulation backend, or on the emulator
# (`python -m allibot.emulator robot=allibot_lab`). The calibration is not told these values.
defaults:
  - allibot
  - _self_
name: allibot_lab
servo:
  # The 12 HK15328D share one tethered 6 V supply that sags to about 5 V under load:
  # torque and speed scale roughly with voltage (1.18 N·m and 300 °/s at 6 V, × 5/6).
  stall_torque_nm: 0.98
  max_speed_deg_s: 250.0
  # An analog hobby servo under load follows a set-point with a bandwidth of about 3 Hz
  # (τ = 1 / (2π · 3 Hz) ≈ 0.053 s) and ignores changes within its deadband (~1° with
  # the gear train's backlash).
  lag_s: 0.053
  deadband_deg: 1.0
# Cables, screws, glue and servo horns that no CAD mass list has: 15 % over nominal.
mass_scale: 1.15
leg:
  # Butyl feet worn smooth on a dusty lab floor grip at about 0.6 of the floor's nominal
  # friction (rubber on clean concrete ~1.0, on dusty vinyl ~0.6).
  foot_grip: 0.6
