# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 6, Dropout DNN arm:
# the paper's gains k_e = 10.5, k_s = 1.5.
defaults:
  - ladder_r5_dropout
  - _self_
gains:
  ke: 10.5
  ks: 1.5
variant: ladder_r6_dropout
