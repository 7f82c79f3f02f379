# @package _global_
# Rung 4 of the way from experiment=composite_main (the paper's text) to the code's setup (experiment=composite_ladder,
# docs/composite.md): d3 plus the code's x(0) = (-1, 1, 0, 0).
study: composite_ladder_d4
disturbance: {noise_snr_db: null}
projection: {kind: none, margin: null}
law: {kf: 20.0}
plant: {x0: [-1.0, 1.0, 0.0, 0.0]}
