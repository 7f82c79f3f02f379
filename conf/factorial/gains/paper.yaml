# @package _global_
# The factorial's gains factor, changed: the paper's k_e = 10.5, k_s = 1.5 (ladder rung 6).
gains:
  ke: 10.5
  ks: 1.5
