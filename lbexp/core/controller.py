"""The control laws.

First order (x_dot = f(x) + u): u = dx_d/dt - Phi_hat - k_e e - k_s sgn(e) (sgn(0) = 0).
Second order (M(q) q_ddot + ... = tau), with the filtered error r = e_dot + alpha e:
tau = M(q) v, v = q_d_ddot - Phi_hat - (alpha + k_r) r + (alpha^2 - 1) e - k_s sgn(r), so that
r_dot = (f - Phi_hat) - k_r r - e - k_s sgn(r) (docs/paper.md "The two-link arm"); k_r is gains.ke.
"""

import numpy as np


def control(xd_dot, phi_hat, e, ke, ks):
    return xd_dot - phi_hat - ke * e - ks * np.sign(e)


def filtered(qd_ddot, phi_hat, e, r, alpha, kr, ks):
    """v, the acceleration the torque tau = M(q) v asks for."""
    return qd_ddot - phi_hat - (alpha + kr) * r + (alpha * alpha - 1.0) * e - ks * np.sign(r)
