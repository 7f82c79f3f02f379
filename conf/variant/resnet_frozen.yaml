# @package _global_
# Null baseline in the ResNet code's setup: resnet_res with Gamma = 0 (theta_hat stays at its draw).
defaults:
  - resnet_res
  - _self_
gains:
  gamma: [0.0]
variant: resnet_frozen
