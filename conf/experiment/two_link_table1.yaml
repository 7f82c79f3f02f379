# @package _global_
# The two-link arm (issue 26) under the filtered-error Lb-DNN controller: DNN against Dropout DNN and
# the two null baselines (frozen, feedback), paired by seed:
#   lbexp run --multirun experiment=two_link_table1 'seed=range(0,30)'
# The plant, x(0) = (-1, 1, 0, 0), q_d(t) and the network (10 hidden tanh layers of 10, theta_hat(0)
# uniform on [-0.5, 0.5)) are those of the group's composite Lb-DNN code (Two Link/Simulate.m, DNNSim.m);
# alpha = 5, k_r = 5 as there, Gamma = I, k_s = 0 (the code has no sign term). Where lbexp departs from
# that code (docs/paper.md "The two-link arm"): its update law is the projection, not sigma-modification;
# the bias enters the input layer only; RK4 at 1 ms, not Euler at 10 ms; 20 s, not 100 s.
defaults:
  - override /plant: two_link
study: two_link_table1
horizon: 20.0
network:
  depth: 10
  width: 10
  init: uniform
  init_low: -0.5
  init_high: 0.5
solver:
  dt: 0.001
metrics:
  transient_end: 2.0
record:
  interval: 0.01
hydra:
  sweeper:
    params:
      variant: arm_dnn,arm_dropout,arm_frozen,arm_feedback
