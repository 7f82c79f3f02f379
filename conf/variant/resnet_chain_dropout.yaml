# @package _global_
# resnet_chain with the seed paper's dropout on every block's hidden layer: 5 of 10 neurons kept, a
# fresh mask every 0.1 s for the first 2 s (dropout=paper), the masks drawn block by block.
defaults:
  - resnet_chain
  - override /dropout: paper
  - _self_
variant: resnet_chain_dropout
