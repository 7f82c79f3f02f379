# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 4, Dropout DNN arm:
# the dropout arm's Gamma after 2 s: 40, as the paper says (the code has 20).
defaults:
  - ladder_r3_dropout
  - _self_
gains:
  gamma: [100.0, 40.0]
variant: ladder_r4_dropout
