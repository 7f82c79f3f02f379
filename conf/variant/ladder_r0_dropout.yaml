# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 0, Dropout DNN arm:
# the authors' code as it is (authors_dnn, authors_dropout).
defaults:
  - authors_dropout
  - _self_
variant: ladder_r0_dropout
