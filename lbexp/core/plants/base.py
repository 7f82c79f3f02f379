"""The plant contract.

A plant is dx/dt = f(x) + u with a desired trajectory x_d(t). A plant module defines three
numba-jitted functions with one signature each, used by the compiled kernel and the reference
alike:

    f(x, out)        out[:] = f(x)          x, out: arrays of shape (n,)
    xd(t, out)       out[:] = x_d(t)
    xd_dot(t, out)   out[:] = dx_d/dt(t)

and the constants N (state dimension) and X0 (the default initial state, a tuple of N floats).
"""

from dataclasses import dataclass
from typing import Callable, Tuple


@dataclass(frozen=True)
class Plant:
    name: str
    n: int
    x0: Tuple[float, ...]
    f: Callable
    xd: Callable
    xd_dot: Callable


def from_module(name, module):
    return Plant(name, module.N, tuple(module.X0), module.f, module.xd, module.xd_dot)
