# @package _global_
# The sparse arm of branch Lb-Dropout-DNN-vs.-Sparse-DNN (experiment=authors_sparse says what differs):
# authors_dropout with each mask held for the whole 0.21 s period and the last one kept after 2 s.
defaults:
  - authors_dropout
  - _self_
dropout:
  policy: keep_last
variant: authors_sparse
