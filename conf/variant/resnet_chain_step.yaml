# @package _global_
# resnet_chain_grad integrated by RK4 at 1 ms instead of forward Euler at 10 ms: what the code's step
# does to the chain.
defaults:
  - resnet_chain_grad
  - _self_
solver:
  method: rk4
  dt: 0.001
variant: resnet_chain_step
