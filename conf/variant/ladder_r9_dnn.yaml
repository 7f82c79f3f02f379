# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 9, DNN arm:
# RK4's step dt = 1e-4 s, lbexp's default (trajectories recorded every 1 ms, which changes no metric).
defaults:
  - ladder_r8_dnn
  - _self_
solver:
  dt: 1.0e-4
record:
  interval: 1.0e-3
variant: ladder_r9_dnn
