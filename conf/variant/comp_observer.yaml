# @package _global_
# The observer-based feedforward: the state-derivative observer's f_hat in place of Phi, no network.
# An arm of experiment=composite_main and composite_authors (docs/composite.md).
law: {kind: observer}
gains: {gamma: [1.0]}
variant: comp_observer
