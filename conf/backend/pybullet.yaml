# PyBullet. Every setting and its default: PybulletBackendConfig in allibot/backends/config.py;
# override with backend.<key>=..., e.g. backend.solver_iterations=100.
defaults:
  - base_pybullet
  - _self_
