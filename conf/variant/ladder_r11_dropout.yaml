# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 11, Dropout DNN arm:
# what the rung changes: RUNGS[11] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r10_dropout
  - _self_
gains:
  gamma: [100.0]
  gamma_switch: []
variant: ladder_r11_dropout
