# @package _global_
# Table I "DNN": the baseline Lb-DNN, no dropout, Gamma = 100 throughout.
defaults:
  - override /dropout: none
  - override /gains: constant
variant: dnn
