# @package _global_
# Branch Lb-Dropout-DNN-vs.-Sparse-DNN (commit d11f0a7), Comparison_PreserveArch.m: RDNN_func_OG.m
# (the main branch's dropout) against RDNN_func_PA.m, which keeps its last mask after 2 s
# (R{j} = R{j}: "preserve the architecture") instead of restoring R = I.
# What differs: in RDNN_func_PA.m the R held after 2 s is the all-zero one (every mask step ends by
# zeroing R, and step 188 is the last mask before 2 s), so the code's sparse network outputs Phi = 0
# for the rest of the run. lbexp's keep_last holds the last drawn mask, what the branch's name and
# the paper describe; its masks are held for the whole 0.21 s period (dropout.policy=keep_last).
study: authors_sparse
hydra:
  sweeper:
    params:
      variant: authors_dropout,authors_sparse
