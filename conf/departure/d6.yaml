# @package _global_
# Rung 6 of the way from experiment=composite_main (the paper's text) to the code's setup (experiment=composite_ladder,
# docs/composite.md): d5 plus the code's update order.
study: composite_ladder_d6
disturbance: {noise_snr_db: null}
projection: {kind: none, margin: null}
law: {kf: 20.0}
plant: {x0: [-1.0, 1.0, 0.0, 0.0]}
deviation: {drift_without_minv: true, gamma_first: true, fhat_lag: true}
