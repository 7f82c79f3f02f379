# @package _global_
# The narrow DNN of branch Lb-Dropout-DNN-Vs.-Narrow-DNN (commit f76e905), Comparison_deltat.m:
# DNN_func.m with 25 hidden layers of 3, x(0) = [12, 1, 15, -15, 12], k_e 45, k_s 0.005, Gamma 40.
defaults:
  - authors_dnn
  - _self_
plant:
  x0: [12.0, 1.0, 15.0, -15.0, 12.0]
network:
  width: 3
gains:
  ke: 45.0
  ks: 0.005
  gamma: [40.0]
variant: authors_narrow_dnn
