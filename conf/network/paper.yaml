# 7 hidden tanh layers of 10, input augmented with 1: 4*10 + 6*100 + 10*3 = 670 weights.
defaults: [network_schema]
depth: 7
width: 10
activation: tanh
bias: true
init: normal
init_std: 3.1622776601683795
