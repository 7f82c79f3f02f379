# @package _global_
# The factorial's gains factor, the code's: k_e = 15, k_s = 0.001.
gains:
  ke: 15.0
  ks: 0.001
