# @package _global_
# resnet_res with network.arch=chain: the ten blocks chained without a shortcut, the code's "fully
# connected" comparison (FulGrad.m).
defaults:
  - resnet_res
  - _self_
network:
  arch: chain
variant: resnet_chain
