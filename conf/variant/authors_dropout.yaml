# @package _global_
# The authors' dropout arm as their code runs it: RDNN_func.m of branch Lb-Dropout-DNN-vs.-Lb-DNN
# (commit f1f0a41), called by Comparison.m line 29 with thresh = 2, r = deltat = 20: a cycle of
# 21 steps (0.21 s), the full network for steps 0..19, a fresh mask keeping 3 of 10 neurons per
# hidden layer for one step at 20, 41, 62, ..., all-zero masks between; Gamma 100, then 20 from
# t = 2 s (RDNN_func.m line 42), when the masks end. Everything else as authors_dnn. What differs
# from the code: the masks come from the run's seed (numpy), not from MATLAB's randperm; the
# reference traces (tests/data/authors) feed Octave's masks through dropout.policy=file instead.
defaults:
  - authors_dnn
  - override /dropout: paper
  - override /gains: switched
  - _self_
dropout:
  policy: authors
  period: 0.21
  keep: 3
  until: 2.0
gains:
  ke: 15.0
  ks: 0.001
  gamma: [100.0, 20.0]
  gamma_switch: [2.0]
variant: authors_dropout
