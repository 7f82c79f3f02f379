# @package _global_
# Branch Effect-of-Dropout-Deactivation-Time (commit 35332a4), Comparison_DeactivationTime.m:
# RDNN_func.m with thresh = 15 (never deactivated within 10 s) and 1. thresh ends the masks and
# switches Gamma to 20 at once (RDNN_func.m lines 38-43), so gains.gamma_switch follows dropout.until.
# What differs: as authors_frequency (this branch's first mask step keeps every neuron).
study: authors_deactivation
gains:
  gamma_switch: ['${dropout.until}']
hydra:
  sweeper:
    params:
      variant: authors_dropout
      dropout.until: 15.0,1.0
