# @package _global_
# Rung 1 of the way from experiment=composite_main (the paper's text) to the code's setup (experiment=composite_ladder,
# docs/composite.md): d0 plus no measurement noise.
study: composite_ladder_d1
disturbance: {noise_snr_db: null}
