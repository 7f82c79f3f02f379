"""network.arch: the composed networks' Phi'^T e against finite differences, against the code's
product of block Jacobians, and against a Kronecker-form Jacobian written out here for m = 2."""

import numpy as np
import pytest

from lbexp.core import activations, network, resnet


def _case(rng, arch, blocks, depth, width, n, bias, keep):
    sizes = network.layer_sizes(n, n, depth, width, bias)
    theta = rng.normal(0, 0.4, resnet.n_weights(sizes, blocks))
    masks = np.zeros((blocks * depth, width))
    for j in range(blocks * depth):
        masks[j, rng.choice(width, keep, replace=False)] = 1.0
    return sizes, theta, masks, rng.normal(size=n), rng.normal(size=n)


def _fd(x, theta, sizes, blocks, arch, masks, code, bias, h=1e-6):
    out = np.empty((len(x), len(theta)))
    for i in range(len(theta)):
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        out[:, i] = (resnet.phi(x, tp, sizes, blocks, arch, masks, code, bias)
                     - resnet.phi(x, tm, sizes, blocks, arch, masks, code, bias)) / (2 * h)
    return out


@pytest.mark.parametrize("trial", range(12))
def test_backward_pass_equals_the_block_product_and_finite_differences(trial):
    rng = np.random.default_rng(100 + trial)
    arch = (resnet.RESNET, resnet.MONO, resnet.CHAIN)[trial % 3]
    blocks, depth, width, n = int(rng.integers(1, 4)), int(rng.integers(1, 3)), int(rng.integers(2, 5)), int(rng.integers(1, 4))
    bias, code = bool(trial % 2), (trial // 3) % len(activations.NAMES)
    sizes, theta, masks, x, e = _case(rng, arch, blocks, depth, width, n, bias, int(rng.integers(1, width + 1)))
    out, g = resnet.grad_e_phi(x, theta, sizes, blocks, arch, masks, code, e, bias)
    J = resnet.jacobian(x, theta, sizes, blocks, arch, masks, code, bias)
    np.testing.assert_array_equal(out, resnet.phi(x, theta, sizes, blocks, arch, masks, code, bias))
    np.testing.assert_allclose(g, J.T @ e, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(J, _fd(x, theta, sizes, blocks, arch, masks, code, bias), rtol=1e-6, atol=1e-8)


def _kron_m2(x, theta, sizes, masks, arch):
    """Phi' of two tanh blocks of one hidden layer, no bias, written out from Kronecker products:
    N_p(z) = W_p^T tanh(V_p^T z), d(V^T z)/d vec(V) = z^T kron I (theta row-major, network.py)."""
    n, L = sizes[0], sizes[1]
    P = n * L + L * n
    V1, W1 = theta[:n * L].reshape(n, L), theta[n * L:P].reshape(L, n)
    V2, W2 = theta[P:P + n * L].reshape(n, L), theta[P + n * L:].reshape(L, n)
    R1, R2 = np.diag(masks[0, :L]), np.diag(masks[1, :L])
    z1 = x                                              # block 1's input
    h1 = V1.T @ z1
    a1 = R1 @ np.tanh(h1)
    N1 = W1.T @ a1
    z2 = x + N1 if arch == resnet.RESNET else N1         # block 2's input
    h2 = V2.T @ z2
    a2 = R2 @ np.tanh(h2)
    D1, D2 = np.diag(1 - np.tanh(h1) ** 2), np.diag(1 - np.tanh(h2) ** 2)
    Id = np.eye(n)
    Xi2 = W2.T @ R2 @ D2 @ V2.T                         # d N_2 / d z_2
    # the output is z_2 + N_2, x + N_2 or N_2, so d out / d N_2 = Id, and d out / d N_1 = Id + Xi_2
    # for resnet (d z_2 / d N_1 = Id), Xi_2 otherwise
    G1 = Id + Xi2 if arch == resnet.RESNET else Xi2
    lam_W1 = np.kron(a1[None, :], Id)
    lam_V1 = W1.T @ R1 @ D1 @ np.kron(z1[None, :], np.eye(L))
    lam_W2 = np.kron(a2[None, :], Id)
    lam_V2 = W2.T @ R2 @ D2 @ np.kron(z2[None, :], np.eye(L))
    return np.hstack([G1 @ lam_V1, G1 @ lam_W1, lam_V2, lam_W2])


@pytest.mark.parametrize("arch", [resnet.RESNET, resnet.MONO, resnet.CHAIN])
def test_two_blocks_match_the_kronecker_form_written_out(arch):
    rng = np.random.default_rng(7)
    sizes, theta, masks, x, e = _case(rng, arch, 2, 1, 4, 3, False, 3)
    J = resnet.jacobian(x, theta, sizes, 2, arch, masks, 0, False)
    np.testing.assert_allclose(J, _kron_m2(x, theta, sizes, masks, arch), rtol=1e-12, atol=1e-13)
    _, g = resnet.grad_e_phi(x, theta, sizes, 2, arch, masks, 0, e, False)
    np.testing.assert_allclose(g, _kron_m2(x, theta, sizes, masks, arch).T @ e, rtol=1e-12, atol=1e-13)


def test_the_architectures_differ_only_by_their_shortcuts():
    rng = np.random.default_rng(3)
    sizes, theta, masks, x, _ = _case(rng, resnet.RESNET, 2, 1, 4, 3, True, 4)
    th1, th2 = resnet.block_thetas(theta, sizes, 2)
    m1, m2 = resnet.block_masks(masks, sizes, 2)
    N1 = network.phi(network.augment(x, True), th1, sizes, m1, 0)
    chain = network.phi(network.augment(N1, True), th2, sizes, m2, 0)
    z2 = x + N1
    res = z2 + network.phi(network.augment(z2, True), th2, sizes, m2, 0)
    np.testing.assert_array_equal(resnet.phi(x, theta, sizes, 2, resnet.CHAIN, masks, 0, True), chain)
    np.testing.assert_array_equal(resnet.phi(x, theta, sizes, 2, resnet.MONO, masks, 0, True), x + chain)
    np.testing.assert_array_equal(resnet.phi(x, theta, sizes, 2, resnet.RESNET, masks, 0, True), res)


def test_one_dense_block_is_the_dense_network_bit_for_bit():
    rng = np.random.default_rng(4)
    sizes, theta, masks, x, e = _case(rng, resnet.DENSE, 1, 3, 5, 3, True, 3)
    a = resnet.grad_e_phi(x, theta, sizes, 1, resnet.DENSE, masks, 0, e, True)
    b = network.grad_e_phi(network.augment(x, True), theta, sizes, masks, 0, e)
    assert all(np.array_equal(u, v) for u, v in zip(a, b))
    # and one chained block is the same network: the composition adds nothing
    c = resnet.grad_e_phi(x, theta, sizes, 1, resnet.CHAIN, masks, 0, e, True)
    assert all(np.array_equal(u, v) for u, v in zip(a, c))


def test_the_transposed_gradient_moves_each_weight_by_its_transposes_gradient():
    # deviation.grad_transposed: the code's kron(I, a^T) against column-major unvec
    rng = np.random.default_rng(5)
    sizes, theta, masks, x, e = _case(rng, resnet.RESNET, 2, 1, 3, 3, False, 3)
    _, g = resnet.grad_e_phi(x, theta, sizes, 2, resnet.RESNET, masks, 0, e, False)
    _, gt = resnet.grad_e_phi(x, theta, sizes, 2, resnet.RESNET, masks, 0, e, False, transposed=True)
    off = resnet.layer_offsets(sizes, 2)
    shapes = [(sizes[j], sizes[j + 1]) for j in range(len(sizes) - 1)] * 2
    for (a, b), lo, hi in zip(shapes, off[:-1], off[1:]):
        np.testing.assert_array_equal(gt[lo:hi], g[lo:hi].reshape(a, b).T.ravel())
    assert not np.array_equal(g, gt)


@pytest.mark.parametrize("arch", [resnet.RESNET, resnet.MONO, resnet.CHAIN])
def test_layer_norms_at_many_points_are_the_jacobians_block_norms(arch):
    rng = np.random.default_rng(11)
    blocks, depth, width, n, bias = 3, 2, 4, 3, True
    sizes = network.layer_sizes(n, n, depth, width, bias)
    S = 5
    X = rng.normal(size=(S, n))
    TH = rng.normal(0, 0.4, (S, resnet.n_weights(sizes, blocks)))
    M = (rng.uniform(size=(S, blocks * depth, width)) < 0.7).astype(float)
    got = resnet.layer_jacobian_norms_many(X, TH, sizes, blocks, arch, M, 0, bias)
    off = resnet.layer_offsets(sizes, blocks)
    for i in range(S):
        J = resnet.jacobian(X[i], TH[i], sizes, blocks, arch, M[i], 0, bias)
        want = [np.linalg.norm(J[:, a:b]) for a, b in zip(off[:-1], off[1:])]
        np.testing.assert_allclose(got[i], want, rtol=1e-12)
