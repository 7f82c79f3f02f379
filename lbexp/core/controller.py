"""u = dx_d/dt - Phi_hat - k_e e - k_s sgn(e) (sgn(0) = 0)."""

import numpy as np


def control(xd_dot, phi_hat, e, ke, ks):
    return xd_dot - phi_hat - ke * e - ks * np.sign(e)
