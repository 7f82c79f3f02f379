# @package _global_
# The authors' main experiment: branch Lb-Dropout-DNN-vs.-Lb-DNN (commit f1f0a41), Comparison.m,
# DNN_func.m against RDNN_func.m, as their code runs it (variant files say what differs), and the
# null baselines authors_frozen and authors_feedback, over seeds:
#   lbexp run --multirun experiment=authors_main 'seed=range(0,100)'
#   lbexp compare --study authors_main --where-a variant=authors_dnn --where-b variant=authors_dropout
# Seed 0 is the authors' own run (MATLAB's default stream at start-up).
study: authors_main
hydra:
  sweeper:
    params:
      variant: authors_dnn,authors_dropout,authors_frozen,authors_feedback
