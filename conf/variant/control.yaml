# @package _global_
# Control row (not in the paper): no dropout, but the dropout rows' gain schedule (100, then 40
# after 2 s). Separates the effect of dropout from the effect of the gain change.
defaults:
  - override /dropout: none
  - override /gains: switched
variant: control
