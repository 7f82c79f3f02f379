# @package _global_
# End of the dropout window from 0.25 s to the whole run (inf), Dropout DNN row (gain switch stays at 2 s).
study: ablate_window
hydra:
  sweeper:
    params:
      variant: dropout
      dropout.until: 0.25,0.5,1.0,2.0,4.0,8.0,inf
