# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 10, DNN arm:
# what the rung changes: RUNGS[10] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r9_dnn
  - override /projection: ball
  - _self_
variant: ladder_r10_dnn
