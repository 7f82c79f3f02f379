# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 7, Dropout DNN arm:
# the paper's delta_t = 0.1 s, and 5 of 10 neurons kept (lbexp's default where the paper is silent).
defaults:
  - ladder_r6_dropout
  - _self_
dropout:
  period: 0.1
  keep: 5
variant: ladder_r7_dropout
