# @package _global_
# Table I "Dropout DNN, delta_t = 0.2 s".
defaults:
  - override /dropout: paper
  - override /gains: switched
variant: period_0.2
dropout:
  period: 0.2
