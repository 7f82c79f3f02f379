# @package _global_
# The factorial (experiment=authors_factorial), Dropout DNN arm at the code's masks and Gamma: each mask for
# one step, zeros between (dropout.policy=authors), Gamma 100 then 20 from 2 s (ladder rung 2).
defaults:
  - ladder_r2_dropout
  - _self_
variant: factorial_dropout
