# @package _global_
# Table I "Dropout DNN, delta_t = 0.05 s".
defaults:
  - override /dropout: paper
  - override /gains: switched
variant: period_0.05
dropout:
  period: 0.05
