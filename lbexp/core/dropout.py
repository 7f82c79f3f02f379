"""Dropout mask schedules: which neurons of each hidden layer are kept, and when.

A schedule is a table of distinct masks and, for each step of the dropout window, the index of
the mask in force (`sched`); after the window the table's last mask holds. Policies
(dropout.policy):

- random (the paper's, the default): a fresh mask every `period` while t < `until`, each hidden
  layer keeping exactly `keep` neurons placed uniformly at random; then R_j = I.
- keep_last: as random, but after the window the last mask stays (the authors' Sparse-DNN
  branch, RDNN_func_PA.m).
- authors: what the authors' RDNN_func.m does (main branch, lines 24-87): `period` is a cycle of
  c steps; the full network for the first c - 1 steps, then at steps c - 1, 2c - 1, ... a fresh
  mask for one step, all-zero masks (Phi_hat = 0, no adaptation) for the c - 1 steps between;
  R_j = I after the window.
- file: masks given by the user (P, depth, width); mask p holds during the p-th period; no
  dropout after P periods or after `until`, whichever is first.
"""

import numpy as np
from numba import njit

POLICIES = ("random", "authors", "keep_last", "file")


@njit(cache=True, inline="always")
def mask_at(k, sched, until_steps, n_steps, last):
    """Index into the mask table of the mask in force during step k (from t_k to t_k + dt),
    k = 0 .. n_steps: the schedule's inside the dropout window, the table's last (`last`) after
    it and at the final sample k = n_steps, which no step follows. The one statement of it, for
    the kernels, the reference and the diagnostics (an njit function runs from Python too)."""
    if k < until_steps and k < n_steps:
        return sched[k]
    return last


@njit(cache=True, inline="always")
def mask_column(mi, last):
    """The trajectory's mask column: the index of the mask in force, -1 once the table's last (the
    mask after the window) holds; the loops and the reference write it by this rule."""
    return mi if mi < last else -1


def draw_masks(rng, n_periods, depth, width, keep):
    """Array (n_periods, depth, width) of 0/1 with exactly `keep` ones per (period, layer)."""
    masks = np.zeros((n_periods, depth, width))
    for p in range(n_periods):
        for j in range(depth):
            masks[p, j, rng.choice(width, size=keep, replace=False)] = 1.0
    return masks


def schedule(policy, rng, period_steps, until_steps, depth, width, keep, file_masks=None):
    """(masks, sched, until_steps): the mask table (its last entry the mask after the window), the
    index in force at each step of the window, and the window's length in steps (file: at most P
    periods). until_steps = 0 means no dropout."""
    ones = np.ones((1, depth, width))
    if until_steps == 0:
        return ones, np.zeros(1, dtype=np.int64), 0
    steps = np.arange(until_steps, dtype=np.int64)
    if policy == "authors":
        c = period_steps
        fresh = np.arange(c - 1, until_steps, c)             # the steps that draw a fresh mask
        drawn = draw_masks(rng, len(fresh), depth, width, keep)
        zeros, last = len(fresh), len(fresh) + 1
        sched = np.full(until_steps, zeros, dtype=np.int64)
        sched[: c - 1] = last                                  # the full network before the first mask
        sched[fresh] = np.arange(len(fresh))
        return np.concatenate([drawn, np.zeros((1, depth, width)), ones]), sched, until_steps
    if policy == "file":
        if file_masks is None:
            raise ValueError("dropout.policy=file: the masks of dropout.masks_file were not given (simulate.prepare reads them)")
        until_steps = min(until_steps, file_masks.shape[0] * period_steps)
        steps = steps[:until_steps]
        drawn = np.asarray(file_masks, dtype=float)
    else:
        drawn = draw_masks(rng, -(-until_steps // period_steps), depth, width, keep)
    after = drawn[-1:] if policy == "keep_last" else ones
    return np.concatenate([drawn, after]), steps // period_steps, until_steps
