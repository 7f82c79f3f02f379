# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 4, Dropout DNN arm:
# what the rung changes: RUNGS[4] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r3_dropout
  - _self_
gains:
  gamma: [100.0, 40.0]
variant: ladder_r4_dropout
