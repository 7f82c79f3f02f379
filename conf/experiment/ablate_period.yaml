# @package _global_
# Switching period delta_t from 0.01 s to 1 s on a log grid (each a whole number of 1e-4 s steps), Dropout DNN row.
study: ablate_period
hydra:
  sweeper:
    params:
      variant: dropout
      dropout.period: 0.01,0.02,0.05,0.1,0.2,0.5,1.0
