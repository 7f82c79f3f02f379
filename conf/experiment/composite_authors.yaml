# @package _global_
# The composite Lb-DNN's code as it runs (patilomkarsudhir/Composite-Adaptive-Lyapunov-Based-Deep-Neural-Network
# at 3500afc, Two Link/Simulate.m and DNNSim.m; docs/composite.md): 10 hidden tanh layers of 10 with a bias on
# every layer, theta_hat(0) = U[-0.5, 0.5), Gamma(0) = I, alpha_1 5, alpha_2 10, alpha_3 20, k_r 5, k_f 20,
# k_theta 1e-4, beta_0 10, Euler at 10 ms for 100 s, x(0) = (-1, 1, 0, 0), no projection, no noise on the
# network arms. The code's departures are switches: deviation.drift_without_minv, gamma_first, fhat_lag.
#   lbexp run --multirun experiment=composite_authors 'seed=range(0,10)'
#   lbexp report composite --study composite_authors
defaults:
  - override /plant: two_link
  - override /variant: comp_composite      # the base an experiment-wide command (lbexp tune) composes; a sweep sets each arm
  - override /dropout: none
  - override /gains: constant
  - override /solver: euler
  - override /projection: none
study: composite_authors
horizon: 100.0
network: {depth: 10, width: 10, init: uniform, init_low: -0.5, init_high: 0.5, bias_every: true}
gains: {ke: 5.0, ks: 0.0, alpha: 5.0}
law: {alpha2: 10.0, alpha3: 20.0, kf: 20.0, k_theta: 0.0001, beta0: 10.0}
deviation: {drift_without_minv: true, gamma_first: true, fhat_lag: true}
solver: {dt: 0.01}
record: {interval: 0.01}
metrics: {transient_end: 50.0}
testset: {points: 100}
hydra:
  sweeper:
    params:
      variant: comp_traditional,comp_composite,comp_observer,comp_frozen,comp_feedback
