"""Ball projection (Krstic, Kanellakopoulos, Kokotovic 1995, Appendix E) with Gamma = gamma I.

P(theta) = ||theta||^2 - theta_bar^2. proj(tau) = tau inside the ball or when tau points inward;
on or outside the boundary with theta^T tau > 0 the outward component is removed.
"""

from numba import njit


@njit(cache=True)
def dot(a, b):
    """a^T b summed in index order: the kernel sums the same way, so both give the same bits."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


def project(theta, tau, theta_bar):
    """Return (proj(tau), active). theta_bar = inf disables the projection."""
    tt = dot(theta, theta)
    if tt < theta_bar * theta_bar:
        return tau, False
    ttau = dot(theta, tau)
    if ttau <= 0.0:
        return tau, False
    return tau - theta * (ttau / tt), True
