# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 3, Dropout DNN arm:
# each mask held for its whole period (dropout.policy=random), not one step then zeros.
defaults:
  - ladder_r2_dropout
  - _self_
dropout:
  policy: random
variant: ladder_r3_dropout
