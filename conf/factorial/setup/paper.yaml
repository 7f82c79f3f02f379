# @package _global_
# The factorial's setup factor, changed: the paper's plant (n = 3), 7 hidden layers of 10 with a bias
# input, N(0, 10) weights (ladder rung 8).
plant:
  name: paper
network:
  depth: 7
  bias: true
  init: normal
