# @package _global_
# The factorial over the authors' choices (experiment=authors_factorial), DNN arm: the authors' code with
# its two slips fixed (ladder rung 2); the solver, gains and setup come from the factorial/* groups.
defaults:
  - ladder_r2_dnn
  - _self_
variant: factorial_dnn
