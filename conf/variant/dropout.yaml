# @package _global_
# Table I "Dropout DNN": masks switch every 0.1 s for t < 2 s; Gamma 100 then 40.
defaults:
  - override /dropout: paper
  - override /gains: switched
variant: dropout
