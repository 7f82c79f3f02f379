"""The plant contract.

A plant is dx/dt = f(x) + u with a desired trajectory x_d(t). A plant module defines three
numba-jitted functions with one signature each, used by the compiled kernel and the reference
alike:

    f(x, out)        out[:] = f(x)          x, out: arrays of shape (n,)
    xd(t, out)       out[:] = x_d(t)
    xd_dot(t, out)   out[:] = dx_d/dt(t)

and the constants N (state dimension) and X0 (the default initial state, a tuple of N floats).

A second-order plant (ORDER = 2, N = 2 m: x = (q, q_dot)) is x_dot = f(x) + (0, M(q)^-1 tau),
with q_ddot's drift in f's last m entries, and defines besides

    mass(x, v, out)        out[:] = M(q) v          v, out: arrays of shape (m,)
    mass_inv(x, tau, out)  out[:] = M(q)^-1 tau

x_d(t) is then the desired state (q_d, q_d_dot) and xd_dot its derivative (q_d_dot, q_d_ddot);
the network, of input x, estimates q_ddot's drift (m outputs), and the filtered-error controller
(docs/paper.md "The two-link arm") computes tau. Built-in plants only: plant.target is first order.
A plant with parameters (NOMINAL, the two-link arm's) gives f_with(x, prm, out) and
mass_inv_with(x, prm, tau, out) too: the true plant under disturbance.uncertainty.
"""

from dataclasses import dataclass
from typing import Callable, Optional, Tuple


@dataclass(frozen=True)
class Plant:
    name: str
    n: int
    x0: Tuple[float, ...]
    f: Callable
    xd: Callable
    xd_dot: Callable
    order: int = 1
    mass: Optional[Callable] = None
    mass_inv: Optional[Callable] = None
    # a plant with parameters (disturbance.uncertainty): their nominal values, and f and M^-1 for given ones
    nominal: Tuple[float, ...] = ()
    f_with: Optional[Callable] = None
    mass_inv_with: Optional[Callable] = None

    @property
    def m(self):
        """Outputs of the network and inputs of the plant: n for a first-order plant, n / 2 for a second-order one."""
        return self.n // self.order


def from_module(name, module):
    order = getattr(module, "ORDER", 1)
    return Plant(name, module.N, tuple(module.X0), module.f, module.xd, module.xd_dot, order,
                 getattr(module, "mass", None), getattr(module, "mass_inv", None), tuple(getattr(module, "NOMINAL", ())),
                 getattr(module, "f_with", None), getattr(module, "mass_inv_with", None))
