"""The loop's passes over the weight vector (weights.py) against numpy and projection.dot, bit for bit.

numpy's elementwise a + c * b is the same two roundings as the vector code's, and
projection.dot is the reference's sum, so equality here is the kernel's equality with the
reference, at every length mod 32 (the masked last block) and with infinities and NaNs.
"""

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from lbexp.core import projection
from lbexp.core.compiled import weights

LENGTHS = list(range(0, 70)) + [95, 96, 97, 670, 671, 1000]


@njit(error_model="numpy")
def _stage(th, dth, kth, ths, c, first):
    return weights.rk4_stage(th, dth, kth, ths, c, first)


@njit(error_model="numpy")
def _final(th, kth, dth, h6):
    return weights.rk4_final(th, kth, dth, h6)


@njit(error_model="numpy")
def _euler(th, dth, dt):
    return weights.euler_step(th, dth, dt)


@njit(error_model="numpy")
def _dot(a, b):
    return weights.dot(a, b)


@njit(error_model="numpy")
def _remove(dth, th, c):
    weights.remove(dth, th, c)


def _vectors(n, seed, special=False):
    rng = np.random.default_rng(seed)
    th, dth, kth = rng.normal(0, 3, (3, n))
    if special and n > 4:
        th[n // 2], dth[1], kth[n - 1] = np.inf, np.nan, -np.inf
    return th, dth, kth


def _same(a, b):
    return np.array_equal(a, b, equal_nan=True)


def _same_sum(s, ref):
    return s == ref or (np.isnan(s) and np.isnan(ref))


@pytest.mark.parametrize("special", [False, True])
def test_rk4_stage_equals_numpy_and_projection_dot(special):
    c = 0.5e-4 * 3.7
    for n in LENGTHS:
        th, dth, kth = _vectors(n, n, special)
        for first in (True, False):
            k, ths = kth.copy(), np.full(n, 99.0)
            s = _stage(th, dth, k, ths, c, first)
            assert _same(k, dth if first else kth + 2.0 * dth), n
            assert _same(ths, th + c * dth), n
            assert _same_sum(s, projection.dot(ths, ths)), n


@pytest.mark.parametrize("special", [False, True])
def test_rk4_final_and_euler_equal_numpy_and_projection_dot(special):
    h6 = 1e-4 / 6.0
    for n in LENGTHS:
        th, dth, kth = _vectors(n, 1000 + n, special)
        t = th.copy()
        s = _final(t, kth, dth, h6)
        assert _same(t, th + h6 * (kth + dth)) and _same_sum(s, projection.dot(t, t)), n
        t = th.copy()
        s = _euler(t, dth, 1e-3)
        assert _same(t, th + 1e-3 * dth) and _same_sum(s, projection.dot(t, t)), n


@pytest.mark.parametrize("special", [False, True])
def test_dot_and_remove_equal_projection(special):
    for n in LENGTHS:
        th, dth, _ = _vectors(n, 2000 + n, special)
        assert _same_sum(_dot(th, dth), projection.dot(th, dth)), n
        assert _same_sum(_dot(th, th), projection.dot(th, th)), n
        d = dth.copy()
        _remove(d, th, 0.37)
        assert _same(d, dth - th * 0.37), n


def test_masked_lanes_change_nothing():
    # a sum of exact zeros stays +0.0 (never -0.0), and elements past the end are never written
    z = -np.zeros(37)
    assert str(_dot(z, z)) == "0.0" and str(projection.dot(z, z)) == "0.0"
    buf = np.arange(40.0)
    th, dth = buf[:37], np.ones(37)
    _euler(th, dth, 1.0)
    assert np.array_equal(buf[37:], [37.0, 38.0, 39.0]) and np.array_equal(buf[:37], np.arange(37.0) + 1.0)


def test_lane_sum_is_the_documented_order():
    rng = np.random.default_rng(3)
    a = rng.normal(0, 1, 100)
    # written out independently: sequential within a lane, then 32 -> 8 -> 4 -> 2 -> 1
    lanes = [0.0] * 32
    for i in range(100):
        lanes[i % 32] += float(a[i]) * float(a[i])
    t = [(lanes[k] + lanes[k + 8]) + (lanes[k + 16] + lanes[k + 24]) for k in range(8)]
    u = [t[k] + t[k + 4] for k in range(4)]
    w = [u[k] + u[k + 2] for k in range(2)]
    assert projection.dot(a, a) == w[0] + w[1] == _dot(a, a)
    assert projection.dot(a, a) == pytest.approx(float(a @ a), rel=1e-13)


def test_strided_arrays_are_a_typing_error():
    # the vector code reads memory contiguously: any other layout must fail to compile, not
    # read the wrong elements
    a = np.ones(64)
    with pytest.raises(TypingError):
        _dot(a[::2], a[::2])
