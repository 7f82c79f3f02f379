# @package _global_
# Null baseline (not in the paper): no network at all, Phi_hat = 0, u = dx_d/dt - k_e e - k_s sgn(e),
# the robust feedback the DNN's control law adds its estimate to. What the DNN gains over it is the network.
defaults:
  - override /dropout: none
  - override /gains: constant
network:
  enabled: false
gains:
  gamma: [0.0]
variant: feedback
