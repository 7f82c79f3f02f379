# @package _global_
# Table I "Dropout DNN, no dropout deactivation": masks switch for the whole run.
# Gain schedule as the "Dropout DNN" row (the paper does not say; docs/paper.md).
defaults:
  - override /dropout: paper
  - override /gains: switched
variant: no_deactivation
dropout:
  until: .inf
