# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 7, DNN arm:
# what the rung changes: RUNGS[7] in lbexp/report/ladder.py (the report's caption); this arm as the rung before.
defaults:
  - ladder_r6_dnn
  - _self_
variant: ladder_r7_dnn
