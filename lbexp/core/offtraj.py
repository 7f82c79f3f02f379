"""Off-trajectory approximation error ||f(x) - Phi(x, I, theta)|| at given points (no dropout);
for a second-order plant, f is q_ddot's drift (the last m entries of the plant's f)."""

import math

import numpy as np
from numba import njit

from . import plants, resnet, sums


def offtraj(plant, theta, sizes, code, bias, X, at=None, net_on=True, blocks=1, arch=resnet.DENSE):
    """(rms, max) over the rows of X of ||f(x) - Phi_hat(x)||, Phi_hat(x) = Phi(x, I, theta).

    net_on=False (network.enabled=false, the feedback baseline): Phi_hat = 0, the estimate that
    controller uses, so the error is ||f(x)|| (the same definition as ferr_rms's), not the error of
    a network it never evaluates. blocks, arch: a composed network's (network.arch, core/resnet.py).

    at (deviation.offtraj_at_state): Phi taken at this one state for every point, f at the point,
    as the authors' Off-Trajectory branch does (DNN_eval.m and RDNN_eval.m pass the current state)."""
    F = np.empty_like(X)
    plant_code = plants.code(plant)
    if plant_code >= 0:
        _f_rows(plant_code, X, F)
    else:                       # a user plant: one call per point from Python
        for i in range(X.shape[0]):
            plant.f(X[i], F[i])
    Y = X if at is None else np.broadcast_to(np.asarray(at, dtype=float), X.shape)
    # the network estimates f's last m entries (all of f for a first-order plant; q_ddot's drift for a second-order one)
    estimate = resnet.phi_batch(Y, theta, sizes, blocks, arch, code, bias) if net_on else 0.0
    err = sums.rows_norm(F[:, X.shape[1] - int(sizes[-1]):] - estimate)
    return rms_max(err)


def rms_max(err):
    """(RMS, max) of the per-point errors: the offtraj_rms and offtraj_max metrics, whichever network made them."""
    return math.sqrt(sums.mean_fsum(err * err)), float(np.max(err))


@njit(cache=True, error_model="numpy")
def _f_rows(plant_code, X, F):
    """F[i] = f(X[i]) for a built-in plant, compiled (a loop from Python costs more than the run's network evaluation)."""
    for i in range(X.shape[0]):
        plants.f(plant_code, X[i], F[i])
