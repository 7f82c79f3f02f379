# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 5, DNN arm:
# what the rung changes: RUNGS[5] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r4_dnn
  - override /solver: rk4
  - _self_
solver:
  dt: 1.0e-3
variant: ladder_r5_dnn
