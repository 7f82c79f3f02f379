# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 9, DNN arm:
# what the rung changes: RUNGS[9] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r8_dnn
  - _self_
solver:
  dt: 1.0e-4
variant: ladder_r9_dnn
