# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 9, Dropout DNN arm:
# what the rung changes: RUNGS[9] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r8_dropout
  - _self_
solver:
  dt: 1.0e-4
variant: ladder_r9_dropout
