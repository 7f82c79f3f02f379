# @package _global_
# The Lb-ResNet as its code runs it (github patilomkarsudhir/Lyapunov-based-ResNet-Adaptive-Control,
# commit 660bafa, Main_Comparative_Simulation.m with DNNSim.m and ResGrad.m): plant resnet10, m = 10
# blocks of one hidden tanh layer of 10 without bias, weights 0.5 U[-1, 1), Gamma 5, k_e 10, k_s 0,
# forward Euler at 0.01 s for 10 s, no projection, and the code's transposed weight gradient
# (blockgrads.m: kron(I, a^T) against column-major unvec; deviation.grad_transposed). What differs
# from the code: lbexp's metrics over the N = 1000 steps (the code's e has a 1001st column), and
# theta_hat(0) from lbexp's stream of the seed (numpy), the same draw for every arch of a seed.
defaults:
  - override /dropout: none
  - override /gains: constant
  - override /projection: none
  - override /solver: euler
plant:
  name: resnet10
network:
  arch: resnet
  blocks: 10
  depth: 1
  width: 10
  bias: false
  init: uniform
  init_low: -0.5
  init_high: 0.5
gains:
  ke: 10.0
  ks: 0.0
  gamma: [5.0]
solver:
  dt: 0.01
record:
  interval: 0.01
deviation:
  grad_transposed: true
variant: resnet_res
