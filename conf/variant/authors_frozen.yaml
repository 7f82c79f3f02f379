# @package _global_
# Null baseline in the authors' setup: authors_dnn with Gamma = 0 (theta_hat stays at the authors'
# U[0, 10) draw).
defaults:
  - authors_dnn
  - _self_
gains:
  gamma: [0.0]
variant: authors_frozen
