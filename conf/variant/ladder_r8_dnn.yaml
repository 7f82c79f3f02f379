# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 8, DNN arm:
# the paper's plant (n = 3, x(0) = [5, 1, -5]), 7 hidden layers with a bias input, N(0, 10) weights.
defaults:
  - ladder_r7_dnn
  - _self_
plant:
  name: paper
network:
  depth: 7
  bias: true
  init: normal
variant: ladder_r8_dnn
