# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 3, Dropout DNN arm:
# what the rung changes: RUNGS[3] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r2_dropout
  - _self_
dropout:
  policy: random
variant: ladder_r3_dropout
