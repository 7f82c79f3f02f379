# @package _global_
# Neurons kept per hidden layer, n_j = 1..10 (10 = masks that switch but drop nothing), Dropout DNN row.
#   lbexp run --multirun experiment=ablate_keep 'seed=range(0,30)'
#   lbexp report grid --study ablate_keep --x dropout.keep --metric e_rms
study: ablate_keep
hydra:
  sweeper:
    params:
      variant: dropout
      dropout.keep: range(1,11)
