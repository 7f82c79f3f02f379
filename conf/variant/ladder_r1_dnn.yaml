# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 1, DNN arm:
# what the rung changes: RUNGS[1] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r0_dnn
  - _self_
deviation:
  xd5_dot: false
variant: ladder_r1_dnn
