# @package _global_
# The reviewers' request for the composite Lb-DNN (docs/composite.md): every arm of experiment=composite_main,
# baselines included, tuned alone with the same budget (Optuna trials over the tuning seeds 1000..1007, two
# objectives: the median e_rms on [50, 100] s and u_rms), then judged at its chosen and at the paper's gains on
# the held-out seeds 0..29, paired by seed:
#   lbexp tune experiment=composite_fair && lbexp report fair --study composite_fair
# The searched keys are each arm's own: k_r and alpha_1 for all, Gamma(0) for the network arms, the observer's
# k_f and alpha_2 where there is an observer, alpha_3 for the composite law.
defaults:
  - composite_main
study: composite_fair
tune:
  controllers:
    comp_traditional: comp_traditional
    comp_composite: comp_composite
    comp_observer: comp_observer
    comp_feedback: comp_feedback
  fixed:
    comp_traditional: [law.kf, law.alpha2, law.alpha3]
    comp_observer: [gains.gamma.0, law.alpha3]
    comp_feedback: [gains.gamma.0, law.kf, law.alpha2, law.alpha3]
  objectives: [e_rms_steady, u_rms]
  trials: 40
  seeds: 8
  seed_base: 1000
  heldout: 30
  search:
    gains.ke: tag(log, interval(0.5, 50.0))
    gains.alpha: tag(log, interval(0.5, 50.0))
    gains.gamma.0: tag(log, interval(0.01, 100.0))
    law.kf: tag(log, interval(1.0, 100.0))
    law.alpha2: tag(log, interval(1.0, 100.0))
    law.alpha3: tag(log, interval(0.1, 100.0))
