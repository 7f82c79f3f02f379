# @package _global_
# Rung 2 of the way from experiment=composite_main (the paper's text) to the code's setup (experiment=composite_ladder,
# docs/composite.md): d1 plus no projection.
study: composite_ladder_d2
disturbance: {noise_snr_db: null}
projection: {kind: none, margin: null}
