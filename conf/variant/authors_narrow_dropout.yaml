# @package _global_
# The dropout arm of branch Lb-Dropout-DNN-Vs.-Narrow-DNN (commit f76e905): RDNN_func.m with 25
# hidden layers of 10, 3 kept, deltat = 10 (a cycle of 11 steps, 0.11 s), thresh = 10 (dropout for
# the whole run, so Gamma stays 40), the plant and gains of authors_narrow_dnn.
defaults:
  - authors_dropout
  - _self_
plant:
  x0: [12.0, 1.0, 15.0, -15.0, 12.0]
dropout:
  period: 0.11
  until: 10.0
gains:
  ke: 45.0
  ks: 0.005
  gamma: [40.0]
  gamma_switch: []
variant: authors_narrow_dropout
