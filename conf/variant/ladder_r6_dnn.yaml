# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 6, DNN arm:
# what the rung changes: RUNGS[6] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r5_dnn
  - _self_
gains:
  ke: 10.5
  ks: 1.5
variant: ladder_r6_dnn
