# @package _global_
# Table II of the composite Lb-DNN paper: its six architectures (conf/shape/), each with the tracking-error-based
# and the composite law, in composite_main's setup (the paper: "the same set of gains"), over seeds:
#   lbexp run --multirun experiment=composite_arch 'seed=range(0,10)'
# The 10 x 10 composite arm's Gamma has 1062^2 entries: about a minute a run at 5 ms.
defaults:
  - composite_main
study: composite_arch
hydra:
  sweeper:
    params:
      shape: l3_n3,l4_n3,l4_n4,l5_n5,l5_n10,l10_n10
      variant: comp_traditional,comp_composite
