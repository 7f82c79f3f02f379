# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 0, Dropout DNN arm:
# what the rung changes: RUNGS[0] in lbexp/report/ladder.py (the report's caption).
defaults:
  - authors_dropout
  - _self_
variant: ladder_r0_dropout
