# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 11, DNN arm:
# what the rung changes: RUNGS[11] in lbexp/report/ladder.py (the report's caption); this arm as the rung before.
defaults:
  - ladder_r10_dnn
  - _self_
variant: ladder_r11_dnn
