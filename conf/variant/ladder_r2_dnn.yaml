# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 2, DNN arm:
# what the rung changes: RUNGS[2] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r1_dnn
  - _self_
deviation:
  dphi_point: false
variant: ladder_r2_dnn
