# @package _global_
# The authors' DNN arm as their code runs it: branch Lb-Dropout-DNN-vs.-Lb-DNN (commit f1f0a41),
# Comparison.m lines 3-27 calling DNN_func.m. Five states, 25 hidden tanh layers of 10 without bias,
# theta_hat(0) = 10*rand(L_vec,1) from MATLAB's stream (seed 0: the stream at start-up), k_e 15,
# k_s 0.001, Gamma 100, forward Euler at 0.01 s for 10 s, no projection, and the code's two
# deviations in this branch (x_d5's derivative, phi' after phi). What differs from the code: the
# metrics follow lbexp's definitions over the N = 1000 steps (the code's e and f - Phi have a
# 1001st column, docs/authors-code.md); seeds other than 0 seed MATLAB's generator with the seed.
defaults:
  - override /dropout: none
  - override /gains: constant
  - override /projection: none
  - override /solver: euler
plant:
  name: five_state
network:
  depth: 25
  width: 10
  bias: false
  init: authors
gains:
  ke: 15.0
  ks: 0.001
  gamma: [100.0]
solver:
  dt: 0.01
record:
  interval: 0.01
deviation:
  xd5_dot: true
  dphi_point: true
variant: authors_dnn
