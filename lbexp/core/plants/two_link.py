"""The two-link planar arm (n = 4, m = 2): the group's Euler-Lagrange benchmark, docs/paper.md
"The two-link arm".

    M(q) q_ddot + V_m(q, q_dot) q_dot + F_d q_dot = tau,
    M   = [[p1 + 2 p3 c2, p2 + p3 c2], [p2 + p3 c2, p2]],
    V_m = [[-p3 s2 q2_dot, -p3 s2 (q1_dot + q2_dot)], [p3 s2 q1_dot, 0]],   F_d = diag(fd1, fd2),

with the parameters of the group's composite Lb-DNN code (Two Link/two_link.m). The state is
x = (q1, q2, q1_dot, q2_dot). A second-order plant (ORDER = 2) gives, beside the contract of
base.py, the drift f(x) = (q_dot, -M^-1 (V_m + F_d) q_dot), whose last m entries are what the
network estimates, and M(q) applied to a vector and its inverse, by which the torque enters:
x_dot = f(x) + (0, M^-1 tau). x_d(t) is the desired state (q_d, q_d_dot) and xd_dot its
derivative (q_d_dot, q_d_ddot), so that e = x - x_d holds both the position and velocity errors.
"""

import math

from numba import njit

N = 4
ORDER = 2
X0 = (-1.0, 1.0, 0.0, 0.0)          # the composite code's X_init (Two Link/Simulate.m)
P1, P2, P3 = 3.473, 0.196, 0.242     # inertia parameters, kg m^2
FD1, FD2 = 5.3, 1.1                  # viscous friction, N m s


# the parameters in the order a per-seed factor scales them (disturbance.uncertainty)
NOMINAL = (P1, P2, P3, FD1, FD2)
N_PARAMS = len(NOMINAL)


@njit(cache=True)
def _mass(q2, prm):
    c2 = math.cos(q2)
    return prm[0] + 2.0 * prm[2] * c2, prm[1] + prm[2] * c2, prm[1]        # M11, M12 = M21, M22


@njit(cache=True)
def _friction_coriolis(x, prm):
    """(V_m + F_d) q_dot."""
    s2 = math.sin(x[1])
    w1 = -prm[2] * s2 * x[3] * x[2] - prm[2] * s2 * (x[2] + x[3]) * x[3] + prm[3] * x[2]
    w2 = prm[2] * s2 * x[2] * x[2] + prm[4] * x[3]
    return w1, w2


@njit(cache=True)
def mass(x, v, out):
    """out = M(q) v, with the nominal parameters (what the controller knows)."""
    m11, m12, m22 = _mass(x[1], NOMINAL)
    out[0] = m11 * v[0] + m12 * v[1]
    out[1] = m12 * v[0] + m22 * v[1]


@njit(cache=True)
def mass_inv_with(x, prm, tau, out):
    """out = M(q)^-1 tau for the parameters prm, by the 2 x 2 inverse (det = M11 M22 - M12^2 > 0:
    M is positive definite)."""
    m11, m12, m22 = _mass(x[1], prm)
    det = m11 * m22 - m12 * m12
    out[0] = (m22 * tau[0] - m12 * tau[1]) / det
    out[1] = (m11 * tau[1] - m12 * tau[0]) / det


@njit(cache=True)
def mass_inv(x, tau, out):
    mass_inv_with(x, NOMINAL, tau, out)


@njit(cache=True)
def f_with(x, prm, out):
    """The drift for the parameters prm."""
    w1, w2 = _friction_coriolis(x, prm)
    m11, m12, m22 = _mass(x[1], prm)
    det = m11 * m22 - m12 * m12
    out[0] = x[2]
    out[1] = x[3]
    out[2] = -(m22 * w1 - m12 * w2) / det
    out[3] = -(m11 * w2 - m12 * w1) / det


@njit(cache=True)
def f(x, out):
    f_with(x, NOMINAL, out)


@njit(cache=True)
def f_authors_with(x, prm, out):
    """deviation.drift_without_minv: the drift as the composite code integrates it (two_link.m's
    f = -(Vm*qdot + Fd*qdot), added to q_ddot as it is): M^-1 left off the Coriolis and friction terms."""
    w1, w2 = _friction_coriolis(x, prm)
    out[0] = x[2]
    out[1] = x[3]
    out[2] = -w1
    out[3] = -w2


@njit(cache=True)
def f_authors(x, out):
    f_authors_with(x, NOMINAL, out)


@njit(cache=True)
def xd(t, out):
    """q_d = 0.25 exp(-sin t) (sin t, cos t) (DNNSim.m's xdi), and q_d_dot."""
    a, s, c = 0.25 * math.exp(-math.sin(t)), math.sin(t), math.cos(t)
    out[0] = a * s
    out[1] = a * c
    # q_d = a v with v = (sin t, cos t): a' = -cos t a, v' = (cos t, -sin t)
    out[2] = a * (c - c * s)
    out[3] = a * (-s - c * c)


@njit(cache=True)
def xd_dot(t, out):
    """(q_d_dot, q_d_ddot); q_d_ddot = a'' v + 2 a' v' + a v'' with a'' = (sin t + cos^2 t) a, v'' = -v."""
    a, s, c = 0.25 * math.exp(-math.sin(t)), math.sin(t), math.cos(t)
    out[0] = a * (c - c * s)
    out[1] = a * (-s - c * c)
    k = s + c * c - 1.0
    out[2] = a * (k * s - 2.0 * c * c)
    out[3] = a * (k * c + 2.0 * c * s)
