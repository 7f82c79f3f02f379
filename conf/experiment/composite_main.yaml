# @package _global_
# The composite Lb-DNN paper's two-link comparison as its text states it (arXiv 2311.13056, Section V.A and
# Appendix IX.1; docs/composite.md): 5 hidden tanh layers of 5 with a bias on every layer, theta_hat(0) =
# U(-0.5, 0.5), Gamma(0) = I, alpha_1 5, alpha_2 10, alpha_3 20, k_r 5, k_f 10, k_theta 1e-4, beta_0 10,
# kappa_0 2 (law.kappa0 null: 2 ||Gamma(0)||, so a tuned Gamma(0) moves it as the code's definition does), x(0) = (1, -1, 0, 0), the drift -M^-1 (C + F) q_dot, the ball projection (its radius, which the
# paper does not give: lbexp's 2 ||theta_hat(0)||), 50 dB measurement noise on every state of every arm,
# Euler at the step `lbexp converge` chose (docs/composite.md), 100 s, RMS over [50, 100] s.
#   lbexp run --multirun experiment=composite_main 'seed=range(0,100)'
#   lbexp report composite
defaults:
  - override /plant: two_link
  - override /variant: comp_composite      # the base an experiment-wide command (lbexp tune) composes; a sweep sets each arm
  - override /dropout: none
  - override /gains: constant
  - override /solver: euler
study: composite_main
horizon: 100.0
plant: {x0: [1.0, -1.0, 0.0, 0.0]}
network: {depth: 5, width: 5, init: uniform, init_low: -0.5, init_high: 0.5, bias_every: true}
gains: {ke: 5.0, ks: 0.0, alpha: 5.0}
law: {alpha2: 10.0, alpha3: 20.0, kf: 10.0, k_theta: 0.0001, beta0: 10.0}    # kappa0 null: 2 ||Gamma(0)||, the paper's 2
disturbance: {noise_snr_db: 50.0}
solver: {dt: 0.005}     # lbexp converge: at 0.01 the composite arm's median ferr_rms is 8 % above 0.0025's; 0.005 within 0.3 %
record: {interval: 0.01}
metrics: {transient_end: 50.0}
testset: {points: 100}
hydra:
  sweeper:
    params:
      variant: comp_traditional,comp_composite,comp_observer,comp_frozen,comp_feedback
