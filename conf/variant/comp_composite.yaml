# @package _global_
# The composite Lb-DNN: Gamma(t) by least squares with forgetting, the prediction error f_hat - Phi in the law.
# An arm of experiment=composite_main and composite_authors (docs/composite.md).
law: {kind: composite}
gains: {gamma: [1.0]}
variant: comp_composite
