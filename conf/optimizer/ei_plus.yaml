# The default: the thesis's bayesopt settings (section 6.3-6.4: K_A = EI-plus, K_D = false,
# K_E = 15, K_S = 3, 3 runs per point) with EI improving on the best observed speed, which
# finds the 5-D gait's body wave where MATLAB's incumbent stays near the baseline's
# (docs/optimizer.md, "Incumbent"); optimizer=matlab is the thesis's exactly. The values are
# the schema's defaults (allibot/config/schema.py, OptimizerConfig).
defaults:
  - base_optimizer
  - _self_
name: ei_plus
