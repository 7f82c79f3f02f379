# @package _global_
# Rung 0 of the way from experiment=composite_main (the paper's text) to the code's setup (experiment=composite_ladder,
# docs/composite.md): the paper as stated.
study: composite_ladder_d0
