# @package _global_
# Initial-weight scale (std) from 0.1 to 10 for both controllers. sigma_w^2 * fan_in = 1 at std 0.316;
# the paper's sqrt(10) is deep in the chaotic regime of random deep tanh networks (docs/paper.md).
study: ablate_init
hydra:
  sweeper:
    params:
      variant: dnn,dropout
      network.init_std: 0.1,0.316,1.0,3.1622776601683795,10.0
