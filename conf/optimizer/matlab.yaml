# The thesis's bayesopt settings exactly (section 6.3-6.4): EI-plus with MATLAB's incumbent, the
# best posterior mean at the sampled points. The rest are the schema's defaults
# (allibot/config/schema.py, OptimizerConfig): K_D = false, K_E = 15, K_S = 3, 3 runs per point.
defaults:
  - base_optimizer
  - _self_
name: matlab
incumbent: posterior_mean
