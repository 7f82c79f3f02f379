# @package _global_
# Disturbances on the dynamics (issue 26), x_dot = f(x) + u + d, each of amplitude 1 (|f| on the
# trajectory is of order 1 to 10): none, constant, a step at 5 s, a 1 Hz sine, white noise of
# intensity 1, band-limited noise (std 1, 1 Hz cutoff): the disturbance group's options
# (conf/disturbance/); DNN against Dropout DNN, the same draws for both arms of a seed. One grid:
#   lbexp run --multirun experiment=ablate_disturbance 'seed=range(0,30)'
#   lbexp report grid --study ablate_disturbance --x disturbance.kind --y variant --metric e_rms
study: ablate_disturbance
hydra:
  sweeper:
    params:
      variant: dnn,dropout
      disturbance: none,constant,step,sine,white,band
