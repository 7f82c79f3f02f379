# @package network
# Table II of the composite Lb-DNN paper: 3 hidden layers of 3 neurons (experiment=composite_arch).
depth: 3
width: 3
