# The Alli-bot, one description read by every backend.
# The thesis gives the topology (5 body links, 4 body yaw joints, 4 legs of hip + knee,
# 12 HK15328D servos, passive wheels under the body, rubber feet, red marker front,
# green marker rear) but no dimensions or masses. ASSUMPTIONS, chosen to be plausible
# for a laser-cut robot of ~60 cm carrying 12 servos of 58 g each:
#   total length ≈ 0.62 m, total mass ≈ 1.9 kg, leg span ≈ 0.26 m.
defaults:
  - base_robot
  - _self_

name: allibot
joint_gap: 0.012            # m between links, where the body servos sit
body_joint_limit_deg: 40.0  # A_B max without self-collision (assumed)
links:                      # head -> tail; joints between them: head, torso, tail 2, tail 1
  - {name: head,        length: 0.10, width: 0.07, height: 0.045, mass: 0.16, wheels: []}
  - {name: front_torso, length: 0.13, width: 0.11, height: 0.050, mass: 0.42, wheels: [-0.045, 0.045]}
  - {name: rear_torso,  length: 0.13, width: 0.11, height: 0.050, mass: 0.42, wheels: [-0.045, 0.045]}
  - {name: tail_1,      length: 0.12, width: 0.06, height: 0.035, mass: 0.14, wheels: [0.0]}
  - {name: tail_2,      length: 0.12, width: 0.04, height: 0.030, mass: 0.08, wheels: [0.0]}
leg:
  thigh_length: 0.065       # hip (yaw) to knee, sideways
  shank_length: 0.070       # knee to foot centre, straight down at knee = 0
  thigh_mass: 0.075         # knee servo + bracket
  shank_mass: 0.030
  foot_radius: 0.012        # butyl-rubber foot
  foot_mass: 0.005
  foot_preload: 0.0         # a planted foot just reaches the wheel plane: wheels and feet share the load
  hip_limit_deg: 45.0       # A_H max without collision (assumed)
  knee_limit_deg: 45.0      # A_K max (assumed; the thesis searches up to 30)
  front_hip_offset: 0.025
  rear_hip_offset: -0.025
wheel:
  radius: 0.018
  mass: 0.010
  axle_damping: 0.0005
# servo: the HK15328D, ServoConfig's defaults (allibot/config/schema.py)
red_marker: {link: front_torso, color: red}
green_marker: {link: rear_torso, color: green}
