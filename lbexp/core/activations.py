"""Smooth activations phi and their derivatives phi'.

Each activation has an integer code so that the compiled kernel can branch on it; the same
scalar functions serve the kernel and (vectorised with numpy) the reference, so both use one
definition of every function.

tanh is lbexp's own (compiled/simd.py): the reference calls the one-lane version and the compiled
kernel the vector ones, all built from one IR definition, so they agree to the bit.
"""

import functools

import numpy as np
from numba import njit, vectorize

from .compiled import simd


@njit(cache=True, error_model="numpy")
def tanh(x):
    return simd.tanh1(x)


NAMES = ("tanh", "sigmoid", "softplus", "swish")
CODE = {name: i for i, name in enumerate(NAMES)}
# the largest slope of each, by code: tanh'(0), sigmoid'(0), softplus' = sigmoid's supremum, swish's
# maximum (at z = 2.39936); sat_share counts a neuron flat below 1e-6 of it (core/learning.py)
MAX_SLOPE = {0: 1.0, 1: 0.25, 2: 1.0, 3: 1.099839320128867}


@njit(cache=True, error_model="numpy")
def act(code, z):
    """phi(z) for a scalar z."""
    if code == 0:
        return tanh(z)
    if code == 1:
        return 0.5 * (1.0 + tanh(0.5 * z))  # overflow-free logistic
    if code == 2:
        return max(z, 0.0) + np.log1p(np.exp(-abs(z)))  # overflow-free log(1 + e^z)
    s = 0.5 * (1.0 + tanh(0.5 * z))
    return z * s


@njit(cache=True, error_model="numpy")
def dact(code, z, a):
    """phi'(z) for a scalar z, given a = phi(z) (saves a transcendental call)."""
    if code == 0:
        return 1.0 - a * a
    if code == 1:
        return a * (1.0 - a)
    if code == 2:
        return 0.5 * (1.0 + tanh(0.5 * z))
    s = 0.5 * (1.0 + tanh(0.5 * z))
    return s + z * s * (1.0 - s)


# The reference path applies the very same scalar functions elementwise (numba ufuncs), so the
# kernel and the reference share one definition of phi, down to the last bit, which the
# chaotic transient would otherwise amplify. They are built on first use: building them, even
# from numba's cache, takes 0.3-0.5 s, which every lbexp command paid at import (the sweep's
# parent, `lbexp --help`) although only the reference and the off-trajectory metric use them.
@functools.cache
def _ufuncs():
    act_u = vectorize(["float64(int64, float64)"], cache=True)(_act_elem)
    dact_u = vectorize(["float64(int64, float64, float64)"], cache=True)(_dact_elem)
    return act_u, dact_u


def _act_elem(code, z):
    return act(code, z)


def _dact_elem(code, z, a):
    return dact(code, z, a)


def act_np(code, z):
    """phi elementwise on an array (reference path)."""
    return _ufuncs()[0](code, z)


def dact_np(code, z, a):
    """phi' elementwise on an array, given a = phi(z) (reference path)."""
    return _ufuncs()[1](code, z, a)
