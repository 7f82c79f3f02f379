# @package _global_
# The two-link arm's Lb-DDNN: the paper's dropout schedule (masks switch every 0.1 s for t < 2 s,
# 5 of 10 neurons kept) at the DNN's gain, so that dropout is the one difference from arm_dnn.
defaults:
  - override /dropout: paper
  - override /gains: constant
gains: {ke: 5.0, ks: 0.0, alpha: 5.0, gamma: [1.0]}
variant: arm_dropout
