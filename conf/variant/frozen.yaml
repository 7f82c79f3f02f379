# @package _global_
# Null baseline (not in the paper): the DNN's network with Gamma = 0, so theta_hat stays at
# theta_hat(0), the same draw as the DNN of the same seed. What the DNN gains over it is learning.
defaults:
  - override /dropout: none
  - override /gains: constant
gains:
  gamma: [0.0]
variant: frozen
