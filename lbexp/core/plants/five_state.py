"""The group's five-state plant (n = 5), docs/paper.md "The group's other plants": f1..f3 are the paper's."""

import math

from numba import njit

from . import paper

N = 5
X0 = (5.0, 1.0, -5.0, 1.0, 3.0)


@njit(cache=True)
def f(x, out):
    paper.f(x[:3], out[:3])
    x1, x2, x3 = x[0], x[1], x[2]
    out[3] = math.sin(x1 + x2 * x2) ** 2 - math.exp(x3) ** 0.5 + (x1 + x3) * x2
    out[4] = math.tanh(x2) + math.cos(x1) ** 2


@njit(cache=True)
def xd(t, out):
    out[0] = 1.0 + math.sin(2.0 * t) + math.cos(0.5 * t) ** 2
    out[1] = 1.0 - math.cos(t)
    out[2] = 1.0 + math.sin(3.0 * t) + math.cos(2.0 * t)
    out[3] = 1.0 + math.sin(t) ** 2
    out[4] = 1.0 - math.sin(2.0 * t) ** 2 * math.cos(t)


@njit(cache=True)
def xd_dot(t, out):
    out[0] = 2.0 * math.cos(2.0 * t) - math.cos(0.5 * t) * math.sin(0.5 * t)
    out[1] = math.sin(t)
    out[2] = 3.0 * math.cos(3.0 * t) - 2.0 * math.sin(2.0 * t)
    out[3] = 2.0 * math.sin(t) * math.cos(t)
    s2, c2 = math.sin(2.0 * t), math.cos(2.0 * t)
    out[4] = -(4.0 * s2 * c2 * math.cos(t) - s2 * s2 * math.sin(t))


@njit(cache=True)
def xd_dot_authors(t, out):
    """deviation.xd5_dot: x_d's derivative as the authors' code writes it (DNN_func.m line 10,
    RDNN_func.m line 48, every five-state branch): d/dt x_d5 lacks the chain-rule factor cos t of
    its second term, sin(2t)^2 sin(t) - 4 sin(2t) cos(2t)."""
    xd_dot(t, out)
    s2, c2 = math.sin(2.0 * t), math.cos(2.0 * t)
    out[4] = s2 * s2 * math.sin(t) - 4.0 * s2 * c2
