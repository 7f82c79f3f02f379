# @package _global_
# Null baseline for the arm: no network, tau = M(q) (q_d_ddot - (alpha + k_r) r + (alpha^2 - 1) e).
defaults:
  - override /dropout: none
  - override /gains: constant
network:
  enabled: false
gains: {ke: 5.0, ks: 0.0, alpha: 5.0, gamma: [0.0]}
variant: arm_feedback
