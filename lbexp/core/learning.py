"""Does the network learn? Diagnostics of a run's weights, from what the kernel and the reference
both return (theta_hat(0), theta_hat(T), snapshots of theta_hat, the share of flat slopes), so
they are the same for either backend and for batched runs.

- theta_moved: ||theta_hat(T) - theta_hat(0)|| / ||theta_hat(0)||.
- learn_layers: the weight layers V_j whose relative change ||V_j(T) - V_j(0)|| / ||V_j(0)||
  exceeds LEARN_THRESHOLD.
- sat_share: the time average, over the steps with a network and a hidden neuron in force, of
  the share of hidden neurons in force whose |phi'| is below 1e-6 of the activation's largest
  slope (closed_loop.sat_threshold): saturated neurons pass no gradient to the layers before them.
- the layer table, on the snapshot grid (closed_loop.snap_every: every m-th trajectory sample, at
  most 101 rows): per weight layer j, jac_j = ||d Phi / d V_j||_F at (x(t), theta_hat(t), the masks
  in force) and moved_j = ||V_j(t) - V_j(0)|| / ||V_j(0)||.
"""

import math

import numpy as np

from . import resnet, sums

LEARN_THRESHOLD = 1e-6


# ||x||_2 exactly rounded (sums.py): np.linalg.norm of a vector is BLAS's dot, whose summation order
# follows the CPU kernel OpenBLAS picks, so its last bit moved between machines
norm = sums.norm


def _rel(a, b):
    nb = norm(b)
    return norm(a - b) / nb if nb > 0 else (0.0 if not np.any(a - b) else math.inf)


def summary(p, raw):
    """theta_moved, learn_layers, sat_share for Problem p's RawResult."""
    off = resnet.layer_offsets(p.sizes, p.blocks)
    moved = [_rel(raw.theta_final[a:b], p.theta0[a:b]) for a, b in zip(off[:-1], off[1:])]
    return {"theta_moved": _rel(raw.theta_final, p.theta0),
            "learn_layers": int(sum(m > LEARN_THRESHOLD for m in moved)),
            "sat_share": raw.sat_sum / raw.sat_steps if raw.sat_steps else math.nan}


def layer_columns(p):
    names = resnet.layer_names(p.sizes, p.blocks, p.arch)
    return ["t"] + [f"jac_{j}" for j in names] + [f"moved_{j}" for j in names]


def layer_table(p, raw, every):
    """(rows, layer_columns(p)) on the snapshot grid; rows after a divergence are NaN."""
    sizes = tuple(int(s) for s in p.sizes)
    off = resnet.layer_offsets(sizes, p.blocks)
    n, k1 = p.plant.n, len(off) - 1
    out = np.full((raw.snap.shape[0], 1 + 2 * k1), np.nan)
    steps = np.arange(raw.snap.shape[0]) * every
    out[:, 0] = steps * p.dt
    good = np.all(np.isfinite(raw.snap), axis=1)
    if not good.any():
        return out, layer_columns(p)
    TH, ks = raw.snap[good], steps[good]
    X = raw.traj[ks // p.record_every, 1:1 + n]
    if p.net_on:
        mi = [p.mask_index(k) for k in ks]
        out[good, 1:1 + k1] = resnet.layer_jacobian_norms_many(X, TH, sizes, p.blocks, p.arch, p.masks[mi], p.act_code,
                                                               p.bias, p.slope_lag)
    else:
        out[good, 1:1 + k1] = 0.0
    for j in range(k1):
        d0 = norm(p.theta0[off[j]:off[j + 1]])
        D = TH[:, off[j]:off[j + 1]] - p.theta0[off[j]:off[j + 1]]
        diff = np.sqrt(sums.rows_fsum(D * D))      # each snapshot's ||V_j(t) - V_j(0)||, as norm() rounds it
        out[good, 1 + k1 + j] = diff / d0 if d0 > 0 else np.where(diff > 0, np.inf, 0.0)
    return out, layer_columns(p)
