"""Integrators by their convergence order on y' = A y, y(t) = expm(A t) y0."""

import numpy as np
import pytest
from scipy.linalg import expm

from lbexp.core.integrate import STEP, steps_for

A = np.array([[0.0, 1.0], [-4.0, -0.3]])
Y0 = np.array([1.0, 0.5])
T = 1.0


def _error(method, n):
    dt = T / n
    y = Y0.copy()
    for k in range(n):
        y = STEP[method](lambda t, v: A @ v, k * dt, y, dt)
    return np.linalg.norm(y - expm(A * T) @ Y0)


@pytest.mark.parametrize("method, order", [("euler", 1), ("rk4", 4)])
def test_convergence_order(method, order):
    ns = [20, 40, 80, 160]
    errs = [_error(method, n) for n in ns]
    slope = np.polyfit(np.log(T / np.array(ns)), np.log(errs), 1)[0]
    assert abs(slope - order) < 0.15, (slope, errs)


def test_steps_for_rejects_off_grid():
    assert steps_for(0.1, 1e-4, "x") == 1000
    with pytest.raises(ValueError, match="dropout.period"):
        steps_for(0.1, 3e-4, "dropout.period")


def _error_forced(method, n, T=1.0):
    """y' = -2 y + cos t, y(0) = 1: y(t) = 3/5 e^{-2t} + (2 cos t + sin t) / 5. Time-dependent, so
    RK4's stage times (t + dt/2, t + dt) are exercised: a wrong one drops the order."""
    dt = T / n
    y = np.array([1.0])
    for k in range(n):
        y = STEP[method](lambda t, v: -2.0 * v + np.cos(t), k * dt, y, dt)
    exact = 0.6 * np.exp(-2.0 * T) + (2.0 * np.cos(T) + np.sin(T)) / 5.0
    return abs(y[0] - exact)


@pytest.mark.parametrize("method, order", [("euler", 1), ("rk4", 4)])
def test_convergence_order_on_a_time_dependent_ode(method, order):
    ns = [10, 20, 40, 80]
    errs = [_error_forced(method, n) for n in ns]
    slope = np.polyfit(np.log(1.0 / np.array(ns)), np.log(errs), 1)[0]
    assert abs(slope - order) < 0.15, (slope, errs)
