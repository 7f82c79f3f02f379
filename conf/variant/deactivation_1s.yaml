# @package _global_
# Table I "Dropout DNN, dropout deactivation after 1 s". Gain schedule as the "Dropout DNN" row.
defaults:
  - override /dropout: paper
  - override /gains: switched
variant: deactivation_1s
dropout:
  until: 1.0
