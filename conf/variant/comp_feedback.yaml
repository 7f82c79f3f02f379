# @package _global_
# Null baseline: no network, tau = M (q_d_ddot - (alpha + k_r) r + (alpha^2 - 1) e), the paper's nonlinear PD.
# An arm of experiment=composite_main and composite_authors (docs/composite.md).
law: {kind: traditional}
gains: {gamma: [0.0]}
network: {enabled: false}
variant: comp_feedback
