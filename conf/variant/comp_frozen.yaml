# @package _global_
# Null baseline: the traditional arm with Gamma = 0 (theta_hat stays theta_hat(0)).
# An arm of experiment=composite_main and composite_authors (docs/composite.md).
law: {kind: traditional}
gains: {gamma: [0.0]}
variant: comp_frozen
