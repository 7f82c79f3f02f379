# @package _global_
# From the composite paper's text to its code's setup, one departure at a time (conf/departure/d0..d7, each
# cumulative, each its own study composite_ladder_dK); the last rung is experiment=composite_authors (10 x 10):
#   lbexp run --multirun experiment=composite_ladder 'seed=range(0,20)'
defaults:
  - composite_main
hydra:
  sweeper:
    params:
      departure: d0,d1,d2,d3,d4,d5,d6,d7
      variant: comp_traditional,comp_composite
