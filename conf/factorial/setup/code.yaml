# @package _global_
# The factorial's setup factor, the code's: five states, 25 hidden layers of 10 without bias, the
# authors' 10 U[0, 1) weights.
plant:
  name: five_state
network:
  depth: 25
  bias: false
  init: authors
