"""The plant of the Lb-DDNN paper, Section V (n = 3)."""

import math

from numba import njit

N = 3
X0 = (5.0, 1.0, -5.0)


@njit(cache=True)
def f(x, out):
    x1, x2, x3 = x[0], x[1], x[2]
    out[0] = x1 * x2 * x2 * math.tanh(x2) + math.sin(x1) ** 2
    out[1] = math.cos(x1 + x2 + x3) ** 3 - math.exp(x2) ** 2 + x1 * x2
    out[2] = x3 * x3 * math.log(1.0 + abs(x1 - x2))


@njit(cache=True)
def xd(t, out):
    out[0] = math.sin(2.0 * t)
    out[1] = -math.cos(t)
    out[2] = math.sin(3.0 * t) + math.cos(-2.0 * t)


@njit(cache=True)
def xd_dot(t, out):
    out[0] = 2.0 * math.cos(2.0 * t)
    out[1] = math.sin(t)
    out[2] = 3.0 * math.cos(3.0 * t) - 2.0 * math.sin(2.0 * t)
