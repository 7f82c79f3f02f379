"""Dense blocks composed with shortcuts (network.arch): the Lb-ResNet of Patil, Le, Griffis and
Dixon (arXiv 2404.07385) and the two compositions its code compares it with.

m blocks N_p: R^n -> R^n, each a dense network of network.py with layer sizes `sizes` =
(n (+1 with bias), the hidden layers, n); theta stacks the blocks' weight vectors in order, and
the masks' rows are the hidden layers of block 1, then block 2, ... (shape (m k, width)).
- resnet: Phi_0 = x, eta_0 = 0, so eta_1 = x; eta_{p+1} = eta_p + N_p(eta_p); Phi = eta_{m+1}
  (the code's ResGrad.m: eta_p = eta_{p-1} + Phi_{p-1}, Phi_p = N_p(eta_p), out eta_m + Phi_m);
- mono: Phi_p = N_p(Phi_{p-1}), one shortcut: Phi = x + Phi_m (MonoResGrad.m);
- chain: Phi_p = N_p(Phi_{p-1}), no shortcut: Phi = Phi_m (FulGrad.m, the code's "fully connected").
dense is network.py's network with m = 1 and no composition: its functions are called unchanged.

Jacobian: with Lambda_p = d N_p / d theta_p and Xi_p = d N_p / d eta_p,
    d Phi / d theta_p = (prod_{q = m}^{p + 1} (I + Xi_q)) Lambda_p     (resnet; Xi_q for mono and chain),
the code's back-propagated product. The update law needs only Phi'^T e, computed by carrying
delta = e back through the blocks: g_p = Lambda_p^T delta, then delta <- delta + Xi_p^T delta
(resnet) or Xi_p^T delta. The compiled pass (compiled/composed.py) does the same operations in the
same order, so the two agree to the bit.
"""

import numpy as np

from . import network
from .activations import act_np, dact_np

ARCHS = ("dense", "resnet", "mono", "chain")
DENSE, RESNET, MONO, CHAIN = range(len(ARCHS))


def n_weights(sizes, blocks):
    return int(blocks) * network.n_weights(tuple(sizes))


def flat_sizes(sizes, blocks):
    """The layer sizes as the loop sees them: the input, every block's hidden layers in order, the
    output (equal to `sizes` for one block). The loop reads the hidden layers' slopes by them."""
    sizes = tuple(int(s) for s in sizes)
    return (sizes[0],) + sizes[1:-1] * int(blocks) + (sizes[-1],)


def block_thetas(theta, sizes, blocks):
    P = network.n_weights(tuple(sizes))
    return [theta[p * P:(p + 1) * P] for p in range(int(blocks))]


def block_masks(masks, sizes, blocks):
    k = len(sizes) - 2
    return [masks[p * k:(p + 1) * k] for p in range(int(blocks))]


def _inputs(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag):
    """(each block's input layer x_a, the output Phi)."""
    eta = np.asarray(x, dtype=float)
    xas = []
    for th_p, m_p in zip(block_thetas(theta, sizes, blocks), block_masks(masks, sizes, blocks)):
        xa = network.augment(eta, bias)
        xas.append(xa)
        out_p = network.phi(xa, th_p, sizes, m_p, code)     # slope_lag moves phi', not Phi
        eta = eta + out_p if arch == RESNET else out_p
    out = np.asarray(x, dtype=float) + eta if arch == MONO else eta
    return xas, out


def phi(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag=False):
    if arch == DENSE:
        return network.phi(network.augment(x, bias), theta, sizes, masks, code)
    return _inputs(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag)[1]


def grad_e_phi(x, theta, sizes, blocks, arch, masks, code, e, bias, slope_lag=False, transposed=False):
    """(Phi, Phi'^T e) at the state x (not augmented: each block augments its own input)."""
    if arch == DENSE:
        return network.grad_e_phi(network.augment(x, bias), theta, sizes, masks, code, e, slope_lag, transposed)
    xas, out = _inputs(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag)
    n = len(x)
    g = np.empty(len(theta))
    P = network.n_weights(tuple(sizes))
    delta = np.asarray(e, dtype=float)
    ths, ms = block_thetas(theta, sizes, blocks), block_masks(masks, sizes, blocks)
    for p in range(int(blocks) - 1, -1, -1):
        _, g[p * P:(p + 1) * P], d_in = network.backward(xas[p], ths[p], sizes, ms[p], code, delta, slope_lag,
                                                         transposed)
        delta = delta + d_in[:n] if arch == RESNET else d_in[:n]
    return out, g


def slopes(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag=False):
    """[R_j phi_j'] for every hidden layer, block after block (the masks' rows)."""
    if arch == DENSE:
        return network.slopes(network.augment(x, bias), theta, sizes, masks, code, slope_lag)
    xas, _ = _inputs(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag)
    out = []
    for xa, th_p, m_p in zip(xas, block_thetas(theta, sizes, blocks), block_masks(masks, sizes, blocks)):
        out += network.slopes(xa, th_p, sizes, m_p, code, slope_lag)
    return out


def input_jacobian(xa, theta, sizes, masks, code, slope_lag=False):
    """Xi = d N / d x_a of one dense block (shape (L_{k+1}, L_0)), from its layers: the oracle's."""
    Vs = network.unpack(theta, sizes)
    _, zs, _ = network.forward(xa, theta, sizes, masks, code, slope_lag)
    J = Vs[-1].T
    for j in range(len(Vs) - 1, 0, -1):
        d = masks[j - 1, : sizes[j]] * dact_np(code, zs[j - 1], act_np(code, zs[j - 1]))
        J = (J * d[None, :]) @ Vs[j - 1].T
    return J


def jacobian(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag=False):
    """Phi' (shape (n, len(theta))) as the product the code forms (ResGrad.m), each block's Lambda_p
    from the paper's Kronecker formula (network.jacobian_kron): the test oracle and the learning
    diagnostics' per-layer norms, not for the hot loop."""
    if arch == DENSE:
        return network.jacobian_kron(network.augment(x, bias), theta, sizes, masks, code, slope_lag)
    n = len(x)
    xas, _ = _inputs(x, theta, sizes, blocks, arch, masks, code, bias, slope_lag)
    ths, ms = block_thetas(theta, sizes, blocks), block_masks(masks, sizes, blocks)
    blocks_out = [None] * int(blocks)
    prod = np.eye(n)
    for p in range(int(blocks) - 1, -1, -1):
        blocks_out[p] = prod @ network.jacobian_kron(xas[p], ths[p], sizes, ms[p], code, slope_lag)
        xi = input_jacobian(xas[p], ths[p], sizes, ms[p], code, slope_lag)[:, :n]
        prod = prod @ (np.eye(n) + xi if arch == RESNET else xi)
    return np.hstack(blocks_out)


def layer_jacobian_norms_many(X, THETA, sizes, blocks, arch, MASKS, code, bias, slope_lag=False):
    """||d Phi / d V_j||_F of every weight layer, block by block, at S points at once (rows of X (S, n),
    THETA (S, P), MASKS (S, blocks k, width)): network.layer_jacobian_norms_many for each block, its
    left factor the shortcuts' product prod_{q > p} (I + Xi_q) (Xi_q for mono and chain), carried
    from the last block to the first. Equal to the norms of jacobian's blocks to rounding."""
    def augmented(Z):
        return np.hstack([Z, np.ones((Z.shape[0], 1))]) if bias else Z
    if arch == DENSE:
        return network.layer_jacobian_norms_many(augmented(X), THETA, sizes, MASKS, code, slope_lag)
    S, n = X.shape
    P = network.n_weights(tuple(sizes))
    k = len(sizes) - 2
    XA, eta = [], X
    for p in range(int(blocks)):                      # each block's input, as _inputs forms it
        XA.append(augmented(eta))
        out_p = network.forward_many(XA[p], THETA[:, p * P:(p + 1) * P], sizes, MASKS[:, p * k:(p + 1) * k], code,
                                     slope_lag)[0]
        eta = eta + out_p if arch == RESNET else out_p
    G = np.broadcast_to(np.eye(n), (S, n, n))
    norms = [None] * int(blocks)
    for p in range(int(blocks) - 1, -1, -1):
        norms[p], G_in = network.layer_jacobian_norms_many(XA[p], THETA[:, p * P:(p + 1) * P], sizes,
                                                           MASKS[:, p * k:(p + 1) * k], code, slope_lag, G, True)
        G = G + G_in[:, :, :n] if arch == RESNET else G_in[:, :, :n]
    return np.hstack(norms)


def phi_batch(X, theta, sizes, blocks, arch, code, bias):
    """Phi(x, I, theta) for each row of X, no masks, each block by network.phi_batch."""
    if arch == DENSE:
        return network.phi_batch(X, theta, sizes, code, bias)
    eta = X
    for th_p in block_thetas(theta, sizes, blocks):
        out_p = network.phi_batch(eta, th_p, sizes, code, bias)
        eta = eta + out_p if arch == RESNET else out_p
    return X + eta if arch == MONO else eta


def layer_names(sizes, blocks, arch):
    """A label for each weight layer, block by block: V_j, or b{p}.V_j for a composed network."""
    k1 = len(sizes) - 1
    if arch == DENSE:
        return [str(j) for j in range(k1)]
    return [f"b{p}_{j}" for p in range(int(blocks)) for j in range(k1)]


def layer_offsets(sizes, blocks):
    """Start of every weight layer in theta, block by block, and the end."""
    off = network.offsets(tuple(sizes))
    P = int(off[-1])
    return np.array([p * P + int(o) for p in range(int(blocks)) for o in off[:-1]] + [int(blocks) * P], dtype=np.int64)
