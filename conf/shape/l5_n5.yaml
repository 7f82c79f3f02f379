# @package network
# Table II of the composite Lb-DNN paper: 5 hidden layers of 5 neurons (experiment=composite_arch).
depth: 5
width: 5
