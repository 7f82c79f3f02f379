# @package _global_
# The seed paper's dropout on the Lb-ResNet and on its chained comparison, in the ResNet code's
# setup, against the same arms without it, over seeds:
#   lbexp run --multirun experiment=resnet_dropout 'seed=range(0,100)'
#   lbexp compare --study resnet_dropout --where-a variant=resnet_res --where-b variant=resnet_res_dropout
study: resnet_dropout
hydra:
  sweeper:
    params:
      variant: resnet_res,resnet_chain,resnet_res_dropout,resnet_chain_dropout
