# @package network
# Table II of the composite Lb-DNN paper: 4 hidden layers of 3 neurons (experiment=composite_arch).
depth: 4
width: 3
