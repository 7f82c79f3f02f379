# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 11, Dropout DNN arm:
# beyond the defaults: the dropout arm keeps the DNN's Gamma = 100 throughout, so the arms differ in dropout alone.
defaults:
  - ladder_r10_dropout
  - _self_
gains:
  gamma: [100.0]
  gamma_switch: []
variant: ladder_r11_dropout
