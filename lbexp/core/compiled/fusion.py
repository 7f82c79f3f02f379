"""The batched loop's fused update (batched.py, lanes.bwd_layer): where the projection cannot act,
a stage's backward pass writes the next stage's weights, and a bound on ||theta_hat|| stands in for
the norm wherever a bound decides as the norm would. Both loops' bits are unchanged by it
(host.FUSE = False turns it off; tests/test_batch.py)."""

import math

from numba import njit

from ..projection import ON_SPHERE

# The fused update's bound on ||theta_hat|| (nb): ||theta + c dth|| <= ||theta|| + c ||dth||, with
# ||dth||^2 = sum over layers of ||a_j||^2 ||delta_j||^2 exactly (an outer product a layer), which
# the backward pass sums (gn), and the projection only shortens dth. GROW covers the rounding of
# every sum (relative errors near 1e-13 at 670 weights). Below the ball's edge, below
# theta_bar^2 ON_SPHERE, or below FINITE_NORM, a bound decides as the norm itself would.
GROW = 1.0 + 1e-9
FINITE_NORM = 1e150          # a norm below it has a finite square


@njit(cache=True, inline="always", error_model="numpy")
def norm_bounds(th2, nb):
    for s in range(th2.shape[0]):
        nb[s] = math.sqrt(th2[s]) * GROW


@njit(cache=True, inline="always", error_model="numpy")
def step_bounds(nb, gsum, h):
    """After a fused step theta + h (sum of its stages' dth, weighted): nb grows by h gsum."""
    for s in range(nb.shape[0]):
        nb[s] = (nb[s] + h * gsum[s]) * GROW


@njit(cache=True, inline="always", error_model="numpy")
def stage_norm(th2, exact, nb, gprev, c, T2b):
    """(||TH||^2 a seed or a bound on it, whether exact) for a stage at theta + c dth_prev."""
    if exact:
        return th2, True
    for s in range(nb.shape[0]):
        b = nb[s] if c == 0.0 else (nb[s] + c * gprev[s]) * GROW
        T2b[s] = b * b
    return T2b, False


@njit(cache=True, inline="always", error_model="numpy")
def fuse_mode(th, kth, ths, junk, dth, sc, gn, method, st, h2, dt):
    """The update arrays (lanes.bwd_layer) for stage st written in its backward pass: Euler's step,
    RK4's next stage (ths, kth) or RK4's final step (theta)."""
    if method == 0:
        sc[0], sc[1], sc[2] = dt, 1.0, 0.0
        return th, kth, th, junk, sc, gn
    if st < 3:
        sc[0], sc[1], sc[2] = h2 if st < 2 else dt, 1.0 if st == 0 else 0.0, 0.0
        return th, kth, ths, kth, sc, gn
    sc[0], sc[1], sc[2] = dt / 6.0, 0.0, 1.0
    return th, kth, th, junk, sc, gn


@njit(cache=True, inline="always", error_model="numpy")
def plain_mode(th, kth, junk, dth, sc, gn):
    """The update arrays for a backward pass that writes dth alone (the projection may act)."""
    sc[0], sc[1], sc[2] = 0.0, 1.0, 0.0
    return th, kth, junk, dth, sc, gn


@njit(cache=True, inline="always", error_model="numpy")
def may_act(T2, theta_bar, live, B):
    """Whether the projection may act on a live seed: ||TH||^2 (or its bound) not below
    theta_bar^2 ON_SPHERE (NaN included)."""
    for s in range(B):
        if live[s] and not (T2[s] < theta_bar[s] * theta_bar[s] * ON_SPHERE):
            return True
    return False
