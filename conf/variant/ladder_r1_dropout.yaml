# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 1, Dropout DNN arm:
# x_d5's derivative with its chain-rule factor cos t.
defaults:
  - ladder_r0_dropout
  - _self_
deviation:
  xd5_dot: false
variant: ladder_r1_dropout
