# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 1, DNN arm:
# x_d5's derivative with its chain-rule factor cos t.
defaults:
  - ladder_r0_dnn
  - _self_
deviation:
  xd5_dot: false
variant: ladder_r1_dnn
