# @package _global_
# The factorial's solver factor, changed: classical RK4 at 1e-3 s (ladder rung 5).
solver:
  method: rk4
  dt: 1.0e-3
