# @package _global_
# The factorial's solver factor, the code's: forward Euler at 0.01 s.
solver:
  method: euler
  dt: 0.01
