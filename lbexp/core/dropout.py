"""Dropout mask schedule: which neurons of each hidden layer are kept, and when.

Masks switch every `period` seconds while t < `until`; each hidden layer keeps exactly `keep`
neurons, placed uniformly at random; after the window every R_j = I.
"""

import numpy as np


def draw_masks(rng, n_periods, depth, width, keep):
    """Array (n_periods, depth, width) of 0/1 with exactly `keep` ones per (period, layer)."""
    masks = np.zeros((n_periods, depth, width))
    for p in range(n_periods):
        for j in range(depth):
            masks[p, j, rng.choice(width, size=keep, replace=False)] = 1.0
    return masks
