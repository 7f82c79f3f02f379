# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 0, DNN arm:
# what the rung changes: RUNGS[0] in lbexp/report/ladder.py (the report's caption).
defaults:
  - authors_dnn
  - _self_
variant: ladder_r0_dnn
