# @package _global_
# The two-link arm's Lb-DNN (experiment=two_link_table1): no dropout, Gamma = I throughout.
defaults:
  - override /dropout: none
  - override /gains: constant
gains: {ke: 5.0, ks: 0.0, alpha: 5.0, gamma: [1.0]}
variant: arm_dnn
