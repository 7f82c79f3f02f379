# @package _global_
# Null baseline for the arm: arm_dnn's network with Gamma = 0 (theta_hat stays at theta_hat(0)).
defaults:
  - override /dropout: none
  - override /gains: constant
gains: {ke: 5.0, ks: 0.0, alpha: 5.0, gamma: [0.0]}
variant: arm_frozen
