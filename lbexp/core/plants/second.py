"""The group's second Lb-DDNN plant (n = 3), docs/paper.md "The group's other plants"."""

import math

from numba import njit

N = 3
X0 = (5.0, 1.0, -1.0)


@njit(cache=True)
def f(x, out):
    out[0] = x[1] * math.sin(x[1]) + x[0]
    out[1] = math.exp(-x[2])
    out[2] = x[0] * x[1] + x[2] * x[2]


@njit(cache=True)
def xd(t, out):
    out[0] = 1.0 + math.cos(0.5 * t) ** 2
    out[1] = 1.0 + math.sin(2.0 * t)
    out[2] = 1.0 + 1.0 - math.cos(t) * math.sin(t) ** 2


@njit(cache=True)
def xd_dot(t, out):
    # d/dt cos^2(t/2) = -cos(t/2) sin(t/2); d/dt cos t sin^2 t = -sin^3 t + 2 sin t cos^2 t
    out[0] = -math.cos(0.5 * t) * math.sin(0.5 * t)
    out[1] = 2.0 * math.cos(2.0 * t)
    s, c = math.sin(t), math.cos(t)
    out[2] = -(-s * s * s + 2.0 * s * c * c)


@njit(cache=True)
def xd_dot_authors(t, out):
    """deviation.xd1_dot_sign: x_d's derivative as the authors' Second-Dynamics branch writes it
    (DNN_func.m and RDNN_func.m, the xdi_dot line): -cos(0.5t) sin(-0.5t), the sign of d/dt x_d1 flipped."""
    xd_dot(t, out)
    out[0] = -math.cos(0.5 * t) * math.sin(-0.5 * t)
