# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 7, Dropout DNN arm:
# what the rung changes: RUNGS[7] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r6_dropout
  - _self_
dropout:
  period: 0.1
  keep: 5
variant: ladder_r7_dropout
