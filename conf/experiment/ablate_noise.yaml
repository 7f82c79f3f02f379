# @package _global_
# Measurement noise (issue 26): the controller sees x + v, v ~ N(0, std^2) drawn anew every step,
# at five levels, DNN against Dropout DNN on the paper's plant; the same draws for both arms of a seed.
#   lbexp run --multirun experiment=ablate_noise 'seed=range(0,30)'
#   lbexp report grid --study ablate_noise --x disturbance.noise_std --y variant --metric e_rms
# Levels: 0 and 0.01 .. 0.3, against |x_d| of about 1 (x_d1 = sin 2t): from a good sensor to a poor one.
study: ablate_noise
hydra:
  sweeper:
    params:
      variant: dnn,dropout
      disturbance.noise_std: 0.0,0.01,0.03,0.1,0.3
