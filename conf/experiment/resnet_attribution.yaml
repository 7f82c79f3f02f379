# @package _global_
# Is the Lb-ResNet's result the shortcuts, the code's gradient or its step? resnet_res and
# resnet_chain as the code runs them, with the true gradient (_grad), and with it under RK4 at 1 ms
# (_step), over seeds:
#   lbexp run --multirun experiment=resnet_attribution 'seed=range(0,100)'
study: resnet_attribution
hydra:
  sweeper:
    params:
      variant: resnet_res,resnet_chain,resnet_res_grad,resnet_chain_grad,resnet_res_step,resnet_chain_step
