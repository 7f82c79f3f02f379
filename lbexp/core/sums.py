"""Sums in an order lbexp fixes, so that a run stores the same bits on every CPU (NUMERICS_VERSION 4).

np.linalg.norm of a vector, np.dot, `@`, np.matmul and np.einsum hand their sums to BLAS or to
numpy's own kernels, whose order of summation follows the CPU kernel OpenBLAS picks (Haswell,
SkylakeX, Sandybridge, ...) or numpy's build: the same config gave two results under one run id.
Nothing a run stores may call them on a run's values (tests/test_portable.py reads core/ for it).
Elementwise operations (+, -, *, /, sqrt) are single IEEE operations, the same bits everywhere,
so everything here is written with them and with math.fsum, in one of two orders:

- exactly rounded (norm, rows_fsum, mean_fsum): math.fsum sums the terms (each an IEEE product)
  without intermediate rounding, so the result is the correctly rounded value, independent of
  any order. Used for the norms of whole weight vectors (theta_bar = margin ||theta_hat(0)||,
  which enters the dynamics, and the learning diagnostics), where a running sum's error would
  grow with the P weights.
- sequential (rows_norm, matmul_rows, stacked_matvec, stacked_matmul_t): a running sum over the
  contraction index in index order, vectorised over the other axes. Used where the terms are few
  (a state's components, a layer's width) and the work is per point or per sample. matmul_rows
  is network.matvec_t's order, so the off-trajectory error's Phi_hat is the forward pass's bits.

The kernel's own sums (compiled/) are its loops, in the order the reference writes out
(projection.dot, network.matvec_t): they never call these.
"""

import math

import numpy as np


def norm(x):
    """||x||_2: the squares (IEEE products) summed exactly, one square root."""
    x = np.asarray(x, dtype=float).ravel()
    return math.sqrt(math.fsum(x * x))


def rows_fsum(X):
    """fsum of each row of a 2-D array, as a float array."""
    X = np.asarray(X, dtype=float)
    return np.array([math.fsum(r) for r in X], dtype=float)


def rows_norm(X):
    """||X[i]||_2 for each row of X (any shape (S, ...): the trailing axes flattened), the squares
    summed in index order."""
    X = np.asarray(X, dtype=float)
    X = X.reshape(X.shape[0], -1)
    s = np.zeros(X.shape[0])
    for j in range(X.shape[1]):
        s = s + X[:, j] * X[:, j]
    return np.sqrt(s)


def stacked_matvec(A, V):
    """out[s] = A[s] @ V[s] (A (S, a), V (S, a, b), or V (1, a, b) for one matrix): each row is
    network.matvec_t(V[s], A[s]), the same bits."""
    out = np.zeros((A.shape[0], V.shape[2]))
    for i in range(V.shape[1]):
        out = out + A[:, i:i + 1] * V[:, i, :]
    return out


def matmul_rows(H, V):
    """H @ V (H (M, a), V (a, b)): stacked_matvec with one matrix for every row."""
    return stacked_matvec(H, V[None])


def stacked_matmul_t(G, V):
    """out[s] = G[s] @ V[s].T (G (S, r, b), V (S, a, b)) -> (S, r, a), summed over b in order."""
    out = np.zeros((G.shape[0], G.shape[1], V.shape[1]))
    for i in range(V.shape[2]):
        out = out + G[:, :, i:i + 1] * V[:, None, :, i]
    return out


def sequential(x):
    """sum(x) as a running sum in index order (for a handful of terms: numpy's np.sum gives the
    same for fewer than 8, but its blocking beyond is numpy's choice)."""
    s = 0.0
    for v in np.asarray(x, dtype=float).ravel():
        s += float(v)
    return s


def mean_fsum(x):
    """The mean of x, its sum exactly rounded (nan for no element)."""
    x = np.asarray(x, dtype=float).ravel()
    return math.fsum(x) / x.size if x.size else math.nan
