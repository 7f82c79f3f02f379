# @package _global_
# Null baseline in the authors' setup: authors_dnn without a network, u = dx_d/dt - k_e e - k_s sgn(e)
# (what the authors' dropout arm runs during its all-zero masks).
defaults:
  - authors_dnn
  - _self_
network:
  enabled: false
gains:
  gamma: [0.0]
variant: authors_feedback
