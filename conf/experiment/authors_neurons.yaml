# @package _global_
# Branch Effect-of-Number-of-Dropout-Neurons (commit f422a2b), HeatMap_n.m: RDNN_func.m keeping
# n = 1..10 neurons per hidden layer, the rest as authors_dropout.
#   lbexp report grid --study authors_neurons --x dropout.keep --metric e_rms
# What differs: as authors_frequency (this branch's first mask step keeps every neuron).
study: authors_neurons
hydra:
  sweeper:
    params:
      variant: authors_dropout
      dropout.keep: range(1,11)
