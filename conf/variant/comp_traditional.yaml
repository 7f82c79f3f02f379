# @package _global_
# The tracking-error-based Lb-DNN: theta_dot = proj(Gamma (Phi'^T r - k_theta theta_hat)), Gamma = I.
# An arm of experiment=composite_main and composite_authors (docs/composite.md).
law: {kind: traditional}
gains: {gamma: [1.0]}
variant: comp_traditional
