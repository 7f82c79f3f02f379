"""User plants for the tests: the contract of lbexp/core/plants/base.py in a module of one's own."""

import math
import types

from numba import njit


@njit(cache=True)
def _f(x, out):
    out[0] = -x[0] + math.sin(x[1])
    out[1] = x[0] * x[1] - x[1]


@njit(cache=True)
def _xd(t, out):
    out[0] = math.sin(t)
    out[1] = math.cos(t)


@njit(cache=True)
def _xd_dot(t, out):
    out[0] = math.cos(t)
    out[1] = -math.sin(t)


@njit(cache=True)
def _raise(x, out):
    raise ValueError("planted failure")


pendulum = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_f, xd=_xd, xd_dot=_xd_dot)
raising = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_raise, xd=_xd, xd_dot=_xd_dot)
