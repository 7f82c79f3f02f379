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
    # once the state has left X0 = (1, 0), and not at x_d(0) = (0, 1): a failure of the run, not of the
    # trial at those points (config/user_plant.py)
    if 0.1 < x[0] < 0.99:
        raise ValueError("planted failure")
    _f(x, out)


@njit(cache=True)
def _raise_always(x, out):
    raise ValueError("no f here")


@njit(cache=True)
def _past_out(x, out):
    _f(x, out)
    out[2] = 0.0            # one past the end: compiled without bounds checks, memory that is not out


@njit(cache=True)
def _scribble(out, k):
    out[k] = 0.0


@njit(cache=True)
def _past_out_late(x, out):
    _f(x, out)
    if 0.1 < x[0] < 0.99:    # once the state has left X0 = (1, 0), and not at x_d(0): after the trial
        _scribble(out, 1 << 40)   # far past out, in a helper: unchecked, a crash in compiled code


@njit(cache=True)
def _hang(x, out):
    _f(x, out)
    while 0.5 < x[0] < 0.9:  # never returns once the state has moved (not at X0, not at x_d(0)): the halt flag is never polled
        out[0] += 1e-300


class _Gain:
    k = 2.0


@njit(cache=True)
def _untypable(x, out):
    out[0] = _Gain.k * x[0]          # plain Python runs it; numba cannot type a Python class
    out[1] = 0.0


@njit(cache=True)
def _one_arg(x):
    return x


@njit(cache=True)
def _into_x(x, out):
    _f(x, out)
    x[0] = 0.0


pendulum = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_f, xd=_xd, xd_dot=_xd_dot)
raising = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_raise, xd=_xd, xd_dot=_xd_dot)
# plants lbexp refuses before the compiled loop sees them (tests/test_user_plants.py)
raises_always = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_raise_always, xd=_xd, xd_dot=_xd_dot)
past_out = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_past_out, xd=_xd, xd_dot=_xd_dot)
past_out_late = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_past_out_late, xd=_xd, xd_dot=_xd_dot)
untypable = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_untypable, xd=_xd, xd_dot=_xd_dot)
one_arg = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_one_arg, xd=_xd, xd_dot=_xd_dot)
into_x = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_into_x, xd=_xd, xd_dot=_xd_dot)
zero_n = types.SimpleNamespace(N=0, X0=(), f=_f, xd=_xd, xd_dot=_xd_dot)
huge_n = types.SimpleNamespace(N=10**12, X0=(1.0, 0.0), f=_f, xd=_xd, xd_dot=_xd_dot)
nan_x0 = types.SimpleNamespace(N=2, X0=(float("nan"), 1.0), f=_f, xd=_xd, xd_dot=_xd_dot)
# a plant whose f never returns once the run is under way: a worker the sweep must kill
hanging = types.SimpleNamespace(N=2, X0=(1.0, 0.0), f=_hang, xd=_xd, xd_dot=_xd_dot)
