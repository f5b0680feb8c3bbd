# MuJoCo (the default backend). Every setting and its default: MujocoBackendConfig in
# allibot/backends/config.py; override with backend.<key>=..., e.g. backend.timestep=0.001.
defaults:
  - base_mujoco
  - _self_
