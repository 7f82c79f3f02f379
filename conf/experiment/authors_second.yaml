# @package _global_
# Branch Lb-Dropout-DNN-vs.-Lb-DNN-Second-Dynamics (commit 2891cc3): the second plant (n = 3,
# x(0) = [5, 1, -1]), its x_d1 derivative with the sign the code gives it, the rest as authors_main.
# What differs: as authors_frequency (this branch's first mask step keeps every neuron).
study: authors_second
plant:
  name: second
deviation:
  xd5_dot: false
  xd1_dot_sign: true
hydra:
  sweeper:
    params:
      variant: authors_dnn,authors_dropout
