# @package _global_
# The factorial (experiment=authors_factorial), Dropout DNN arm: each mask held for its period
# (dropout.policy=random), Gamma 100 then 20 from 2 s (the code's).
defaults:
  - factorial_dropout
  - _self_
dropout:
  policy: random
variant: factorial_dropout_held
