# @package network
# Table II of the composite Lb-DNN paper: 10 hidden layers of 10 neurons (experiment=composite_arch).
depth: 10
width: 10
