# @package _global_
# resnet_res with the true gradient, Phi'^T e (deviation.grad_transposed off): what the code's
# transposed gradient does to the resnet.
defaults:
  - resnet_res
  - _self_
deviation:
  grad_transposed: false
variant: resnet_res_grad
