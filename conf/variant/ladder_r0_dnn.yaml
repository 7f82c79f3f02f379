# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 0, DNN arm:
# the authors' code as it is (authors_dnn, authors_dropout).
defaults:
  - authors_dnn
  - _self_
variant: ladder_r0_dnn
