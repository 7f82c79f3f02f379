# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 4, DNN arm:
# the dropout arm's Gamma after 2 s: 40, as the paper says (the code has 20); this arm as the rung before.
defaults:
  - ladder_r3_dnn
  - _self_
variant: ladder_r4_dnn
