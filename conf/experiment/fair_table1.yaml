# @package _global_
# A fair comparison (docs/findings.md): tune k_e, k_s and Gamma before and after the 2 s switch
# for the DNN and for the Dropout DNN separately, with the same budget (trials, tuning seeds
# 1000..1007), on two objectives (median e_rms and u_paper: a Pareto front each); then judge
# each controller at its chosen gains and at the paper's on the held-out seeds 0..29, paired by seed.
#   lbexp tune experiment=fair_table1 && lbexp report fair
# The DNN is tuned in the control row's structure (no dropout, Gamma switched at 2 s), so that both
# controllers search the same four gains; its paper-gain row is the paper's DNN (Gamma 100 throughout).
# The null baselines (frozen: Gamma = 0; feedback: no network) are tuned the same way over k_e and
# k_s alone, with the same budget, so that each controller is also judged against no learning at
# its own best gains. Gamma's range reaches down to 1e-3 (log scale), near no learning.
study: fair_table1
tune:
  controllers:
    dnn: control
    dropout: dropout
    frozen: frozen
    feedback: feedback
  fixed:
    frozen: [gains.gamma.0, gains.gamma.1]
    feedback: [gains.gamma.0, gains.gamma.1]
  objectives: [e_rms, u_paper]
  trials: 40
  seeds: 8
  seed_base: 1000
  heldout: 30
  search:
    gains.ke: tag(log, interval(1.0, 100.0))
    gains.ks: interval(0.0, 5.0)
    gains.gamma.0: tag(log, interval(0.001, 1000.0))
    gains.gamma.1: tag(log, interval(0.001, 1000.0))
