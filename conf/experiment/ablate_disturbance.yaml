# @package _global_
# Disturbances on the dynamics (issue 26), x_dot = f(x) + u + d, each of amplitude 1 (|f| on the
# trajectory is of order 1 to 10): constant, a step at 5 s, a 1 Hz sine, white noise of intensity 1,
# band-limited noise (std 1, 1 Hz cutoff); DNN against Dropout DNN, the same draws for both arms of a
# seed. The undisturbed runs join the study by the second command (kind none takes no amplitude):
#   lbexp run --multirun experiment=ablate_disturbance 'seed=range(0,30)'
#   lbexp run --multirun experiment=ablate_disturbance disturbance.kind=none disturbance.amplitude=0 'seed=range(0,30)'
#   lbexp report grid --study ablate_disturbance --x disturbance.kind --y variant --metric e_rms
study: ablate_disturbance
disturbance:
  amplitude: 1.0
  start: 5.0
  frequency: 1.0
hydra:
  sweeper:
    params:
      variant: dnn,dropout
      disturbance.kind: constant,step,sine,white,band
