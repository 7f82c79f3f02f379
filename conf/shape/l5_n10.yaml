# @package network
# Table II of the composite Lb-DNN paper: 5 hidden layers of 10 neurons (experiment=composite_arch).
depth: 5
width: 10
