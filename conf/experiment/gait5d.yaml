# @package _global_
# The trot on the rough floor at 0 deg, five parameters tuned: the thesis's three plus the
# body wave's phase against the leg cycle and the lag between body joints (cycles).
#   python -m allibot experiment=gait5d            (benchmarks/bench_peers.py races peers on it)
defaults:
  - override /terrain: rough
  - override /gait: trot
slope: 0
gait:
  search_space:
    A_K: [15.0, 30.0]
    A_B: [15.0, 30.0]
    T: [3.0, 6.0]
    body_phase: [-0.5, 0.5]
    phase_lag: [-0.3, 0.3]
