# @package _global_
# Branch Off-Trajectory-Function-approximation-Dropout-DNN-vs.-DNN (commit 4ba49f5),
# Comparison_OffTrajectory.m: DNN against Dropout DNN, judged off the trajectory with Phi_hat taken
# at the state reached rather than at each test point (DNN_eval.m, RDNN_eval.m get the current state),
# as deviation.offtraj_at_state does for lbexp's offtraj_rms.
# What differs: the code draws its 100 test points uniformly in [-0.25, 0.25]^5 and averages the
# error over every step; lbexp's points fill balls of offtraj.radius around x_d and the error is taken
# at the final weights. This branch's RDNN_func.m also steps time as t = i dt (not (i - 1) dt) and
# keeps the zeroed masks after 2 s (R{j} = R{j}); lbexp does not reproduce those two.
study: authors_offtraj
deviation:
  offtraj_at_state: true
hydra:
  sweeper:
    params:
      variant: authors_dnn,authors_dropout
