# @package _global_
# resnet_res with network.arch=mono: the ten blocks chained with one shortcut, x + Phi_m (MonoResGrad.m;
# the code's Arch3="Mono").
defaults:
  - resnet_res
  - _self_
network:
  arch: mono
variant: resnet_mono
