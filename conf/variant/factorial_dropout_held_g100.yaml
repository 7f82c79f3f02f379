# @package _global_
# The factorial (experiment=authors_factorial), Dropout DNN arm: masks held for their period and the DNN's
# Gamma = 100 throughout.
defaults:
  - factorial_dropout_held
  - _self_
gains:
  gamma: [100.0]
  gamma_switch: []
variant: factorial_dropout_held_g100
