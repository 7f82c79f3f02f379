"""The DNN Phi(x, R, theta) = V_k^T R_k phi(... V_1^T R_1 phi(V_0^T x_a)) and its Jacobian.

Layout. Layer sizes are L_0 .. L_{k+1}; V_j has shape (L_j, L_{j+1}); theta stacks the V_j
flattened row-major, so theta[off[j] + a * L_{j+1} + b] = V_j[a, b]. With that ordering the
paper's Kronecker formula d(V_j^T a)/d theta_j = a^T kron I_{L_{j+1}} holds as written (row-major
vec(V) is column-major vec(V^T)). Masks are an array of shape (k, max width) of 0/1: row j-1
multiplies the activation output of hidden layer j (R_0 = I always).
"""

import numpy as np

from . import sums
from .activations import act_np, dact_np


def layer_sizes(n_in, n_out, depth, width, bias):
    """L_0 .. L_{k+1} as a tuple: input (plus 1 with bias), `depth` hidden layers, output."""
    return (n_in + (1 if bias else 0),) + (width,) * depth + (n_out,)


def offsets(sizes):
    """Start of each V_j in theta, plus the total length as the last entry."""
    off = [0]
    for a, b in zip(sizes[:-1], sizes[1:]):
        off.append(off[-1] + a * b)
    return np.array(off, dtype=np.int64)


def n_weights(sizes):
    return int(offsets(sizes)[-1])


def unpack(theta, sizes):
    """[V_0, .., V_k] as views into theta."""
    off = offsets(sizes)
    return [theta[off[j]:off[j + 1]].reshape(sizes[j], sizes[j + 1]) for j in range(len(sizes) - 1)]


def pack(Vs):
    return np.concatenate([np.asarray(V, dtype=float).ravel() for V in Vs])


def augment(x, bias):
    return np.concatenate([x, [1.0]]) if bias else np.asarray(x, dtype=float)


def matvec_t(V, a):
    """V^T a, accumulated over the rows of V in order (as the kernel does, so both give the same bits)."""
    z = np.zeros(V.shape[1])
    for i in range(V.shape[0]):
        z = z + V[i] * a[i]
    return z


def matvec(V, d):
    """V d, accumulated over the columns of V in order (as the kernel does)."""
    z = np.zeros(V.shape[0])
    for i in range(V.shape[1]):
        z = z + V[:, i] * d[i]
    return z


def forward(xa, theta, sizes, masks, code, slope_lag=False):
    """Phi and the layer values needed by the backward pass.

    Returns (out, zs, acts): zs[j] is the point at which hidden layer j+1's slope phi' is taken
    (shape (L_{j+1},)): its pre-activation; acts[j] the (masked) input to V_j, acts[0] = xa.

    slope_lag (deviation.dphi_point, off in lbexp's own experiments): for hidden layers 2..k the
    slope is taken at V_{j-1}^T (R_{j-1} phi_j) instead, as the authors' blockgrads_DNN.m (line 39)
    and blockgrads_RDNN.m (line 37) do by evaluating sech2 after phi has been overwritten.
    """
    Vs = unpack(theta, sizes)
    acts, zs = [xa], []
    h = matvec_t(Vs[0], xa)
    for j in range(1, len(Vs)):
        phi_j = act_np(code, h)
        zs.append(matvec_t(Vs[j - 1], masks[j - 2, : sizes[j]] * phi_j) if slope_lag and j >= 2 else h)
        a = phi_j * masks[j - 1, : sizes[j]]
        acts.append(a)
        h = matvec_t(Vs[j], a)
    return h, zs, acts


def phi(xa, theta, sizes, masks, code):
    return forward(xa, theta, sizes, masks, code)[0]


def grad_e_phi(xa, theta, sizes, masks, code, e, slope_lag=False, transposed=False):
    """Phi'^T e, the gradient of e^T Phi with respect to theta, by one backward pass."""
    out, g, _ = backward(xa, theta, sizes, masks, code, e, slope_lag, transposed)
    return out, g


def backward(xa, theta, sizes, masks, code, e, slope_lag=False, transposed=False):
    """(Phi, Phi'^T e, (d Phi / d xa)^T e): grad_e_phi and the gradient with respect to the input
    (the block Jacobian Xi^T e a residual network carries back through its shortcuts, resnet.py).

    transposed (deviation.grad_transposed): layer j's gradient written as vec of delta a_j^T in
    place of vec of a_j delta^T, as the ResNet code's blockgrads.m builds Lambda with kron(I, a^T)
    while unvec reads the weights column-major: every weight gets its transpose's gradient."""
    Vs = unpack(theta, sizes)
    out, zs, acts = forward(xa, theta, sizes, masks, code, slope_lag)
    g = np.empty(n_weights(sizes))
    off = offsets(sizes)
    delta = np.asarray(e, dtype=float)
    for j in range(len(Vs) - 1, -1, -1):
        g[off[j]:off[j + 1]] = (np.outer(delta, acts[j]) if transposed else np.outer(acts[j], delta)).ravel()
        if j > 0:
            a = act_np(code, zs[j - 1])
            delta = masks[j - 1, : sizes[j]] * dact_np(code, zs[j - 1], a) * matvec(Vs[j], delta)
    return out, g, matvec(Vs[0], delta)


def phi_batch(X, theta, sizes, code, bias):
    """Phi(x, I, theta) for each row of X (shape (M, n)) -> (M, n) (offtraj.py's points): each
    product in matvec_t's order (sums.matmul_rows), so each row is phi's bits with no masks."""
    Vs = unpack(theta, sizes)
    H = np.hstack([X, np.ones((X.shape[0], 1))]) if bias else X
    H = sums.matmul_rows(H, Vs[0])
    for V in Vs[1:]:
        H = sums.matmul_rows(act_np(code, H), V)
    return H


def slopes(xa, theta, sizes, masks, code, slope_lag=False):
    """[R_j phi_j'] for hidden layers j = 1..k: the masked slopes the backward pass multiplies by."""
    _, zs, _ = forward(xa, theta, sizes, masks, code, slope_lag)
    return [masks[j, : sizes[j + 1]] * dact_np(code, z, act_np(code, z)) for j, z in enumerate(zs)]


def layer_jacobian_norms(xa, theta, sizes, masks, code, slope_lag=False):
    """||d Phi / d V_j||_F for j = 0..k at one point: layer_jacobian_norms_many for one sample."""
    return layer_jacobian_norms_many(np.asarray(xa, float)[None], np.asarray(theta, float)[None], sizes,
                                     np.asarray(masks, float)[None], code, slope_lag)[0]


def _stacked(THETA, sizes):
    """[V_0, .., V_k] of S weight vectors at once, each (S, L_j, L_{j+1}) (views into THETA)."""
    off = offsets(sizes)
    return [THETA[:, off[j]:off[j + 1]].reshape(THETA.shape[0], sizes[j], sizes[j + 1]) for j in range(len(sizes) - 1)]


def forward_many(XA, THETA, sizes, MASKS, code, slope_lag=False):
    """forward at S points at once (rows of XA (S, L_0), THETA (S, P), MASKS (S, k, width)):
    (Phi (S, L_{k+1}), zs, acts), each stacked over the points; each product in matvec_t's order
    (sums.stacked_matvec), so each point has forward's bits."""
    Vs = _stacked(THETA, sizes)
    acts, zs = [XA], []
    h = sums.stacked_matvec(XA, Vs[0])
    for j in range(1, len(Vs)):
        phi_j = act_np(code, h)
        m_prev = MASKS[:, j - 2, : sizes[j]] if j >= 2 else None
        zs.append(sums.stacked_matvec(m_prev * phi_j, Vs[j - 1]) if slope_lag and j >= 2 else h)
        a = phi_j * MASKS[:, j - 1, : sizes[j]]
        acts.append(a)
        h = sums.stacked_matvec(a, Vs[j])
    return h, zs, acts


def layer_jacobian_norms_many(XA, THETA, sizes, MASKS, code, slope_lag=False, G0=None, through=False):
    """||d Phi / d V_j||_F for j = 0..k at S points at once (rows of XA (S, L_0), THETA (S, P), MASKS
    (S, k, width)), without forming the Jacobian.

    Phi'_j[i, (a, b)] = acts_j[a] G_j[i, b] with G_j = d Phi / d z_{j+1} (z_{k+1} = Phi), so its
    Frobenius norm is ||acts_j|| ||G_j||_F; G_k = I and G_{j-1} = (G_j V_j^T) R_j phi_j'; the slope
    points as forward's (slope_lag included). Every product and norm in an order sums.py fixes (the
    same bits on every CPU): a diagnostic, equal to jacobian_kron's block norms to rounding.

    G0 (S, r, L_{k+1}): a left factor in place of G_k = I (the norms of G0 d Phi / d V_j: a block of a
    composed network, resnet.layer_jacobian_norms_many); through: also return G_{-1} = G_0 V_0^T,
    the factor carried to the input (S, r, L_0)."""
    S, k1 = XA.shape[0], len(sizes) - 1
    Vs = _stacked(THETA, sizes)
    _, zs, acts = forward_many(XA, THETA, sizes, MASKS, code, slope_lag)
    G = np.broadcast_to(np.eye(sizes[-1]), (S, sizes[-1], sizes[-1])) if G0 is None else G0
    out = np.empty((S, k1))
    for j in range(k1 - 1, -1, -1):
        out[:, j] = sums.rows_norm(acts[j]) * sums.rows_norm(G)
        if j > 0:
            z = zs[j - 1]
            G = sums.stacked_matmul_t(G, Vs[j]) * (MASKS[:, j - 1, : sizes[j]] * dact_np(code, z, act_np(code, z)))[:, None, :]
    if through:
        return out, sums.stacked_matmul_t(G, Vs[0])
    return out


def jacobian_kron(xa, theta, sizes, masks, code, slope_lag=False):
    """Phi' (shape (L_{k+1}, len(theta))) from the paper's Kronecker-product formula.

    Phi'_j = (prod_{l=k}^{j+1} (R_l V_l)^T phi_l') ((phi_j^T R_j) kron I_{L_{j+1}}); the test
    oracle, not for the hot loop.
    """
    Vs = unpack(theta, sizes)
    k = len(Vs) - 1
    _, zs, acts = forward(xa, theta, sizes, masks, code, slope_lag)
    R = [np.eye(sizes[0])] + [np.diag(masks[j - 1, : sizes[j]]) for j in range(1, k + 1)]
    dphi = [None] + [np.diag(dact_np(code, zs[j - 1], act_np(code, zs[j - 1]))) for j in range(1, k + 1)]
    blocks = []
    for j in range(k + 1):
        left = np.eye(sizes[k + 1])
        for m in range(k, j, -1):
            left = left @ (R[m] @ Vs[m]).T @ dphi[m]
        # acts[j] already carries R_j: phi_j^T R_j
        blocks.append(left @ np.kron(acts[j][None, :], np.eye(sizes[j + 1])))
    return np.hstack(blocks)
