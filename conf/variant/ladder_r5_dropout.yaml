# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 5, Dropout DNN arm:
# classical RK4 at dt = 1e-3 s instead of forward Euler at 1e-2 s.
defaults:
  - ladder_r4_dropout
  - override /solver: rk4
  - _self_
solver:
  dt: 1.0e-3
variant: ladder_r5_dropout
