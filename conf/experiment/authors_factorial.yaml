# @package _global_
# A full 2^5 factorial over the attribution ladder's principal changes (docs/authors-code.md), so
# that each change's effect on the Dropout DNN's paired improvement over the DNN is measured in
# every context of the others, not after the rungs before it. The base is the authors' code with
# its two slips fixed (ladder rung 2). Factors, the code's level first:
#   masks   each mask for one step, zeros between (authors) | held for its period      (dropout arm)
#   gamma   the dropout arm's Gamma after 2 s: 20 | the DNN's 100                      (dropout arm)
#   solver  forward Euler at 0.01 s | RK4 at 1e-3 s                                   (both arms)
#   gains   k_e 15, k_s 0.001 | the paper's 10.5, 1.5                                (both arms)
#   setup   five states, 25 layers, no bias, 10 U[0,1) | the paper's plant, 7 layers with a bias, N(0, 10)
# The dropout arm's two factors are its four variants; the DNN arm is the same run in all four.
# Every cell runs both arms on the same seeds:
#   lbexp run --multirun experiment=authors_factorial 'seed=range(0,100)' && lbexp report factorial
study: authors_factorial
hydra:
  sweeper:
    params:
      variant: factorial_dnn,factorial_dropout,factorial_dropout_held,factorial_dropout_g100,factorial_dropout_held_g100
      +factorial/solver: euler,rk4
      +factorial/gains: code,paper
      +factorial/setup: code,paper
