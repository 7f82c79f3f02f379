# @package _global_
# The six rows of the paper's Table I, the control row and the two null baselines (frozen, feedback), paired by seed:
#   lbexp run --multirun experiment=paper_table1 seed=range(0,30)
study: paper_table1
hydra:
  sweeper:
    params:
      variant: dnn,control,dropout,period_0.2,period_0.05,no_deactivation,deactivation_1s,frozen,feedback
