"""Ball projection (Krstic, Kanellakopoulos, Kokotovic 1995, Appendix E) with Gamma = gamma I.

P(theta) = ||theta||^2 - theta_bar^2. proj(tau) = tau inside the ball or when tau points inward;
on or outside the boundary with theta^T tau > 0 the outward component is removed.

That operator keeps theta_hat in the ball only in exact arithmetic: it makes dtheta/dt tangent
to the sphere, and a finite step along a tangent leaves the sphere by about |step|^2 /
(2 theta_bar), which ratchets up with Gamma = 100. Its discrete counterpart (to_ball), applied
after every full step, scales a theta_hat outside the ball back onto the sphere: it never acts
while the trajectory stays inside, and what it removes per step is O(dt^2), so it converges
to the continuous operator as dt -> 0 (tests/test_projection.py).

Inner products are summed in LANES interleaved partial sums (element i into lane i mod LANES),
then combined by a fixed tree. A single running sum over 670 weights is a chain of 670
dependent additions, which cost more than the rest of a right-hand side; lanes let the
compiled kernel (compiled/codegen.py) keep four vector accumulators busy, and because the order is
fixed here, kernel and reference still agree to the bit.
"""

import numpy as np
from numba import njit

LANES = 32
# The continuous operator acts on or outside the ball. The discrete projection puts theta_hat
# on the sphere only to rounding, a few ulp inside it about half the time; read as inside, the
# next step would keep its outward component and leave the ball by O(dt) instead of O(dt^2).
# So the boundary is ||theta||^2 >= theta_bar^2 ON_SPHERE, within 1e-12 relative.
ON_SPHERE = 1.0 - 1e-12


@njit(cache=True)
def combine(s):
    """The tree that reduces the 32 lanes: 32 -> 8 -> 4 -> 2 -> 1 (vector-width halving)."""
    t = (s[0:8] + s[8:16]) + (s[16:24] + s[24:32])
    u = t[0:4] + t[4:8]
    w = u[0:2] + u[2:4]
    return w[0] + w[1]


@njit(cache=True)
def dot(a, b):
    """a^T b: a[i] * b[i] accumulated in index order into lane i mod LANES, then combine()."""
    s = np.zeros(LANES)
    for i in range(a.shape[0]):
        s[i % LANES] += a[i] * b[i]
    return combine(s)


def to_ball(theta, theta_bar):
    """The discrete projection, in place: theta outside the ball is scaled onto its sphere.

    Returns (whether it acted, ||theta|| / theta_bar - 1 before it did)."""
    tt = dot(theta, theta)
    if not tt > theta_bar * theta_bar:
        return False, 0.0
    norm = np.sqrt(tt)
    theta *= theta_bar / norm
    return True, norm / theta_bar - 1.0


def project(theta, tau, theta_bar, gamma_theta=None):
    """Return (proj(tau), active). theta_bar = inf disables the projection. gamma_theta: Gamma theta
    for a matrix gain (the composite law): the outward component removed along it, tau - Gamma theta
    (theta^T tau) / (theta^T Gamma theta), so that theta_dot stays tangent to the sphere."""
    tt = dot(theta, theta)
    if tt < theta_bar * theta_bar * ON_SPHERE:
        return tau, False
    ttau = dot(theta, tau)
    if ttau <= 0.0:
        return tau, False
    if gamma_theta is None:
        return tau - theta * (ttau / tt), True
    return tau - gamma_theta * (ttau / dot(theta, gamma_theta)), True
