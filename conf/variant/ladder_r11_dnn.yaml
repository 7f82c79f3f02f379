# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 11, DNN arm:
# beyond the defaults: the dropout arm keeps the DNN's Gamma = 100 throughout, so the arms differ in dropout alone; this arm as the rung before.
defaults:
  - ladder_r10_dnn
  - _self_
variant: ladder_r11_dnn
