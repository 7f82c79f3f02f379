# @package _global_
# Branch Lb-Dropout-DNN-Vs.-Narrow-DNN (commit f76e905): a DNN of width 3 against a Dropout DNN of
# width 10 keeping 3 (variant files authors_narrow_dnn, authors_narrow_dropout).
# What differs: the script draws both networks' weights from one stream (246 numbers, then 2500);
# lbexp draws each from the seed's start. As authors_frequency, this branch's first mask step keeps
# every neuron.
study: authors_narrow
hydra:
  sweeper:
    params:
      variant: authors_narrow_dnn,authors_narrow_dropout
