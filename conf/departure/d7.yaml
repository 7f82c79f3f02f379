# @package _global_
# Rung 7 of the way from experiment=composite_main (the paper's text) to the code's setup (experiment=composite_ladder,
# docs/composite.md): d6 plus the code's 10 ms step.
study: composite_ladder_d7
disturbance: {noise_snr_db: null}
projection: {kind: none, margin: null}
law: {kf: 20.0}
plant: {x0: [-1.0, 1.0, 0.0, 0.0]}
deviation: {drift_without_minv: true, gamma_first: true, fhat_lag: true}
solver: {dt: 0.01}
