# @package _global_
# Branch Effect-of-Dropout-Frequency (commit 1adf8a7), Comparison_deltat.m: RDNN_func.m with
# deltat = 20 and 5, i.e. cycles of 21 and 6 steps (0.21 s and 0.06 s), the rest as authors_dropout.
# What differs: this branch's RDNN_func.m sets the kept neurons without first clearing R, so its
# first mask step (step 20, when R is still I) keeps every neuron; lbexp's authors policy draws a
# mask there as the main branch does.
study: authors_frequency
hydra:
  sweeper:
    params:
      variant: authors_dropout
      dropout.period: 0.21,0.06
