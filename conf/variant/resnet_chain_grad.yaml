# @package _global_
# resnet_chain with the true gradient, Phi'^T e (deviation.grad_transposed off): what the code's
# transposed gradient does to the chain.
defaults:
  - resnet_chain
  - _self_
deviation:
  grad_transposed: false
variant: resnet_chain_grad
