# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 10, Dropout DNN arm:
# the ball projection, margin 2: lbexp's defaults (variant=dnn, variant=dropout).
defaults:
  - ladder_r9_dropout
  - override /projection: ball
  - _self_
variant: ladder_r10_dropout
