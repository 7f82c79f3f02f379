# @package _global_
# Rung 3 of the way from experiment=composite_main (the paper's text) to the code's setup (experiment=composite_ladder,
# docs/composite.md): d2 plus the code's k_f = 20.
study: composite_ladder_d3
disturbance: {noise_snr_db: null}
projection: {kind: none, margin: null}
law: {kf: 20.0}
