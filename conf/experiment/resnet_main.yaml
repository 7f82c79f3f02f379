# @package _global_
# The Lb-ResNet paper's comparison (Patil, Le, Griffis, Dixon, arXiv 2404.07385) as its code runs
# it (conf/variant/resnet_res.yaml), its three architectures and the null baselines, over seeds:
#   lbexp run --multirun experiment=resnet_main 'seed=range(0,100)'
#   lbexp report resnet
study: resnet_main
hydra:
  sweeper:
    params:
      variant: resnet_res,resnet_chain,resnet_mono,resnet_frozen,resnet_feedback
