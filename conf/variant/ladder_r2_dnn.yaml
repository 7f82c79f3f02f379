# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 2, DNN arm:
# phi' taken at each layer's pre-activation.
defaults:
  - ladder_r1_dnn
  - _self_
deviation:
  dphi_point: false
variant: ladder_r2_dnn
