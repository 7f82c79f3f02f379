# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 8, DNN arm:
# what the rung changes: RUNGS[8] in lbexp/report/ladder.py (the report's caption).
defaults:
  - ladder_r7_dnn
  - _self_
plant:
  name: paper
network:
  depth: 7
  bias: true
  init: normal
variant: ladder_r8_dnn
