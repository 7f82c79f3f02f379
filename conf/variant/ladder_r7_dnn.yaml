# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 7, DNN arm:
# the paper's delta_t = 0.1 s, and 5 of 10 neurons kept (lbexp's default where the paper is silent); this arm as the rung before.
defaults:
  - ladder_r6_dnn
  - _self_
variant: ladder_r7_dnn
