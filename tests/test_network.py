"""Phi'^T e: the backward pass against the paper's Kronecker formula and central differences."""

import numpy as np
import pytest

from lbexp.core import activations, network


def _case(rng, depth, width, n, bias, keep, n_out=None):
    n_out = n if n_out is None else n_out
    sizes = network.layer_sizes(n, n_out, depth, width, bias)
    theta = rng.normal(0, 0.5, network.n_weights(sizes))
    masks = np.zeros((depth, width))
    for j in range(depth):
        masks[j, rng.choice(width, keep, replace=False)] = 1.0
    x = rng.normal(size=n)
    return sizes, theta, masks, network.augment(x, bias), rng.normal(size=n_out)


@pytest.mark.parametrize("trial", range(16))
def test_backward_pass_equals_kronecker_formula_and_finite_differences(trial):
    # trials 12..15: a second-order plant's network, 2 m inputs (q, q_dot) and m outputs
    rng = np.random.default_rng(trial)
    depth, width, n = int(rng.integers(1, 5)), int(rng.integers(2, 7)), int(rng.integers(1, 4))
    n_in = 2 * n if trial >= 12 else n
    bias, keep = bool(trial % 2), int(rng.integers(1, width + 1))
    code = trial % len(activations.NAMES)
    sizes, theta, masks, xa, e = _case(rng, depth, width, n_in, bias, keep, n)
    _, g = network.grad_e_phi(xa, theta, sizes, masks, code, e)
    J = network.jacobian_kron(xa, theta, sizes, masks, code)
    assert J.shape == (n, len(theta))
    np.testing.assert_allclose(g, J.T @ e, rtol=1e-12, atol=1e-13)
    h = 1e-6
    fd = np.empty((n, len(theta)))
    for i in range(len(theta)):
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        fd[:, i] = (network.phi(xa, tp, sizes, masks, code) - network.phi(xa, tm, sizes, masks, code)) / (2 * h)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-8)


def test_paper_network_has_670_weights():
    assert network.n_weights(network.layer_sizes(3, 3, 7, 10, True)) == 670


def test_dropped_neurons_get_no_update():
    rng = np.random.default_rng(5)
    sizes, theta, masks, xa, e = _case(rng, 3, 6, 3, True, 2)
    _, g = network.grad_e_phi(xa, theta, sizes, masks, 0, e)
    for j, V in enumerate(network.unpack(g, sizes)[1:], start=1):
        dropped = masks[j - 1, : sizes[j]] == 0
        assert np.all(V[dropped] == 0.0)          # rows fed by a dropped neuron
        assert np.any(V[~dropped] != 0.0)


@pytest.mark.parametrize("name", activations.NAMES)
def test_activation_derivative_matches_central_difference(name):
    code = activations.CODE[name]
    z = np.linspace(-6, 6, 241)
    h = 1e-6
    fd = (activations.act_np(code, z + h) - activations.act_np(code, z - h)) / (2 * h)
    np.testing.assert_allclose(activations.dact_np(code, z, activations.act_np(code, z)), fd, rtol=1e-7, atol=1e-9)
