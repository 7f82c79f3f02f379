# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 3, DNN arm:
# what the rung changes: RUNGS[3] in lbexp/report/ladder.py (the report's caption); this arm as the rung before.
defaults:
  - ladder_r2_dnn
  - _self_
variant: ladder_r3_dnn
