"""Dropout mask schedule: which neurons of each hidden layer are kept, and when.

Masks switch every `period` seconds while t < `until`; each hidden layer keeps exactly `keep`
neurons, placed uniformly at random; after the window every R_j = I.
"""

import math

import numpy as np


def n_mask_periods(period, until, horizon):
    """How many distinct masks the run uses (0 when dropout is off)."""
    if period is None:
        return 0
    end = min(until, horizon)
    return max(0, math.ceil(end / period - 1e-9))


def draw_masks(rng, n_periods, depth, width, keep):
    """Array (n_periods, depth, width) of 0/1 with exactly `keep` ones per (period, layer)."""
    masks = np.zeros((n_periods, depth, width))
    for p in range(n_periods):
        for j in range(depth):
            masks[p, j, rng.choice(width, size=keep, replace=False)] = 1.0
    return masks
