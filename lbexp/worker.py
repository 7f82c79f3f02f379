"""Imported once by a sweep's fork server (runner.prestart), so that every worker forks warm.

A worker needs lbexp's simulation modules and numba (0.4 s to import), numba's compilation
target, which numba sets up on its first compiled call by importing its whole library and
scipy.linalg (about 1 s), and the reference's ufuncs (0.3 s). Done here, each worker inherits
them instead of paying 1.5-2.5 s at its first run. Nothing here compiles a kernel: on an empty
cache that stays the workers' job, side by side under jitcache's locks.
"""

import numpy as np

from .core import activations
from .record import execute          # the workers' entry point
from .simulate import simulate       # the numerical core, numba and numpy with it

__all__ = ["execute", "simulate"]

activations.tanh(0.0)       # a first cached call: numba's target is set up, forks inherit it
activations.dact_np(0, np.zeros(1), activations.act_np(0, np.zeros(1)))   # builds both ufuncs
