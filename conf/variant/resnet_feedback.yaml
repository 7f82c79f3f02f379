# @package _global_
# Null baseline in the ResNet code's setup: no network, u = dx_d/dt - k_e e (the code's ZeroSim.m).
defaults:
  - resnet_res
  - _self_
network:
  enabled: false
  arch: dense
  blocks: 1
  init: normal
  init_low: null
  init_high: null
deviation:
  grad_transposed: false
gains:
  gamma: [0.0]
variant: resnet_feedback
