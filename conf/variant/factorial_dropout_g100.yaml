# @package _global_
# The factorial (experiment=authors_factorial), Dropout DNN arm: the code's masks, and the DNN's Gamma = 100
# throughout (not 20 after 2 s).
defaults:
  - factorial_dropout
  - _self_
gains:
  gamma: [100.0]
  gamma_switch: []
variant: factorial_dropout_g100
