# @package network
# Table II of the composite Lb-DNN paper: 4 hidden layers of 4 neurons (experiment=composite_arch).
depth: 4
width: 4
