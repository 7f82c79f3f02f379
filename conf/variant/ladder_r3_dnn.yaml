# @package _global_
# The attribution ladder (experiment=authors_ladder), rung 3, DNN arm:
# each mask held for its whole period (dropout.policy=random), not one step then zeros; this arm as the rung before.
defaults:
  - ladder_r2_dnn
  - _self_
variant: ladder_r3_dnn
