"""The composite adaptive Lb-DNN and its arms on a second-order plant: the readable reference.

Patil, Griffis, Makumi, Dixon, "Simultaneous Online System Identification and Control using
Composite Adaptive Lyapunov-Based Deep Neural Networks" (arXiv 2311.13056), docs/composite.md. With
r = e_dot + alpha_1 e and the network Phi(X, theta) of the whole state X = (q, q_dot), a bias on
every layer:

    u            = g^+ (q_d_ddot - ff - (alpha_1 + k_r) r + (alpha_1^2 - 1) e),   g = M^-1
    r_hat_dot    = g u - q_d_ddot + f_hat + alpha_2 (r - r_hat) + alpha_1 (r - alpha_1 e)
    f_hat        = k_f (r - r_hat) + int (k_f alpha_2 + 1)(r - r_hat)           (the observer)
    traditional: theta_dot = proj(Gamma_0 (Phi'^T r - k_theta theta)),         Gamma_0 = gamma I
    composite:   theta_dot = proj(Gamma (Phi'^T (r + alpha_3 (f_hat - Phi)) - k_theta theta)),
                 Gamma_dot = beta Gamma - Gamma Phi'^T Phi' Gamma,   beta = beta_0 (1 - ||Gamma|| / kappa_0)
    observer:    no network; ff = f_hat (the observer-based feedforward)

ff is Phi for the network arms. The loop is explicit Euler over (x, theta, Gamma, r_hat, int);
two departures of the authors' code are switches (deviation.gamma_first: theta_dot uses Gamma after
this step's update; deviation.fhat_lag: f_hat from r_n and r_hat_{n+1}).

||Gamma|| (the code's norm, the spectral norm) is not computed to machine precision by any cheap
iteration here: near its top Gamma's spectrum is a continuum (directions the regressor has barely
excited), where power iteration and Lanczos converge like 1/k (docs/composite.md). lbexp uses
instead (law.gamma_norm=bound) the scalar c_{n+1} = c_n + dt beta_n c_n, c_0 = ||Gamma(0)||: the
Euler step of Gamma along a direction never excited. Gamma_n <= c_n I exactly (c_n I - Gamma_n is a
positive sum of A A^T terms), with equality while some direction is unexcited; measured, c_n equals
the spectral norm to 1e-15 over the first ~500 steps of the 5 x 5 arm, and exceeds it by 1.6e-6
after 30 s. So ||Gamma|| <= kappa_0 holds by construction. law.gamma_norm=power is the power
iteration (spectral), warm-started: a lower bound. Every sum runs in an order fixed here, so the
compiled loop (compiled/composite_loop.py) gives these bits.
"""

import math
from dataclasses import dataclass

import numpy as np

from . import disturbance, sums
from .activations import act_np, dact_np
from .closed_loop import DIVERGED, OK, RawResult, n_samples, n_snaps, snap_every, traj_columns
from .projection import dot, project, to_ball

LAWS = ("gradient", "traditional", "composite", "observer")
GRADIENT, TRADITIONAL, COMPOSITE, OBSERVER = range(len(LAWS))
# the power iteration stops when ||Gamma v|| grows by no more than this share (a few ulp)
SPECTRAL_TOL = 4.0 * np.finfo(float).eps
SPECTRAL_CAP = 200          # iterations at most per step; the most any step took is a metric
LAMBDA_SAMPLES = 20         # lambda_min(Gamma) at most this many times a run, and at its end
EXTRA_COLUMNS = ("gamma_norm", "fhat_err", "gamma_min")


@dataclass(frozen=True)
class Law:
    """What the composite family adds to a Problem (problem.build fills it from the law.* keys)."""
    kind: int
    gamma0: float        # Gamma(0) = gamma0 I; traditional: Gamma = gamma0 I throughout
    kappa0: float        # the bound on ||Gamma|| in beta
    beta0: float
    k_theta: float
    alpha2: float
    alpha3: float
    kf: float
    power: bool = False  # law.gamma_norm=power: ||Gamma|| by power iteration, not the bound c_n
    gamma_first: bool = False
    fhat_lag: bool = False


def columns(n, m):
    """The trajectory's columns: closed_loop's, ||Gamma||, ||f - f_hat|| (the observer's error) and
    lambda_min(Gamma) (on the samples that fall on its grid, lambda_every; NaN between)."""
    return traj_columns(n, m) + list(EXTRA_COLUMNS)


# --- the network with a bias on every layer (network.bias_every) -------------------------------
# sizes L_0 .. L_{k+1} without the bias; V_j has shape (L_j + 1, L_{j+1}), its last row the bias,
# stored row-major as network.py's layers are: theta[off[j] + a * L_{j+1} + b] = V_j[a, b]

def offsets(sizes):
    off = [0]
    for a, b in zip(sizes[:-1], sizes[1:]):
        off.append(off[-1] + (a + 1) * b)
    return np.array(off, dtype=np.int64)


def n_weights(sizes):
    return int(offsets(sizes)[-1])


def _layer(theta, off, sizes, j):
    return theta[off[j]:off[j + 1]].reshape(sizes[j] + 1, sizes[j + 1])


def _affine(V, a):
    """V^T (a, 1): accumulated over V's rows in order, the bias row last."""
    z = np.zeros(V.shape[1])
    for i in range(a.shape[0]):
        z = z + V[i] * a[i]
    return z + V[a.shape[0]]


def forward(x, theta, sizes, code):
    """(Phi, acts, slopes): acts[j] the input of layer j (acts[0] = x), slopes[j-1] phi'_j."""
    off = offsets(sizes)
    acts, slopes = [np.asarray(x, dtype=float)], []
    h = _affine(_layer(theta, off, sizes, 0), acts[0])
    for j in range(1, len(sizes) - 1):
        a = act_np(code, h)
        slopes.append(dact_np(code, h, a))
        acts.append(a)
        h = _affine(_layer(theta, off, sizes, j), a)
    return h, acts, slopes


def phi_and_jacobian(x, theta, sizes, code):
    """(Phi, Phi') with Phi' of shape (m, P): one backward pass per output."""
    off = offsets(sizes)
    out, acts, slopes = forward(x, theta, sizes, code)
    m = sizes[-1]
    J = np.empty((m, off[-1]))
    for c in range(m):
        g = np.zeros(m)
        g[c] = 1.0
        for j in range(len(sizes) - 2, -1, -1):
            aug = np.concatenate([acts[j], [1.0]])
            J[c, off[j]:off[j + 1]] = (aug[:, None] * g[None, :]).ravel()
            if j > 0:
                V = _layer(theta, off, sizes, j)
                h = np.zeros(sizes[j])
                for o in range(g.shape[0]):         # V[:L_j] g, over V's columns in order
                    h = h + V[:sizes[j], o] * g[o]
                g = h * slopes[j - 1]
    return out, J


def phi_rows(X, theta, sizes, code):
    """Phi at each row of X (the test set): forward's bits, row by row."""
    return np.array([forward(x, theta, sizes, code)[0] for x in X]).reshape(X.shape[0], sizes[-1])


def model_error(p, theta, X):
    """norm(f(x) - Phi(x, theta)) at each row of X, f the drift's last m entries (Phi = 0 without a
    network, the estimate the feedback arm uses): the test set's and the off-trajectory error."""
    n, m = p.plant.n, p.plant.m
    F = np.empty((X.shape[0], n))
    for i in range(X.shape[0]):
        if p.uncertain:
            p.plant.f_with(X[i], p.prm, F[i])
        else:
            p.plant.f(X[i], F[i])
    est = phi_rows(X, theta, tuple(int(s) for s in p.sizes), p.act_code) if p.net_on else 0.0
    return sums.rows_norm(F[:, n - m:] - est)


# --- Gamma --------------------------------------------------------------------------------------

def gamma_times(G, v):
    """G v summed over G's rows in order (G is symmetric: G v = sum_j G[j] v_j)."""
    w = np.zeros(G.shape[0])
    for j in range(G.shape[0]):
        w = w + G[j] * v[j]
    return w


def _norm(w):
    """norm(w), its squares summed in index order (the compiled loop's _norm)."""
    return math.sqrt(sums.sequential(w * w))


def spectral(G, v):
    """(||G||_2, the unit vector, iterations): power iteration from the unit vector v, until
    ||G v|| grows by at most SPECTRAL_TOL of itself (it never falls for a symmetric G: Cauchy-Schwarz)."""
    mu, it = -math.inf, 0
    while it < SPECTRAL_CAP:
        w = gamma_times(G, v)
        nw = _norm(w)
        it += 1
        if not nw > 0.0 or not math.isfinite(nw):
            return nw, v, it
        v = w / nw
        if nw - mu <= SPECTRAL_TOL * nw:
            return nw, v, it
        mu = nw
    return mu, v, it


def lower_factor(G):
    """The lower factor of G = L L^T, or None where a pivot is not positive (G not positive definite)."""
    P = G.shape[0]
    L = np.zeros((P, P))
    for j in range(P):
        s = G[j:, j].copy()
        for k in range(j):
            s = s - L[j:, k] * L[j, k]
        if not s[0] > 0.0:
            return None
        d = math.sqrt(s[0])
        L[j, j] = d
        L[j + 1:, j] = s[1:] / d
    return L


def _solve(L, b):
    """(L L^T)^-1 b, column by column in order."""
    P = L.shape[0]
    z = b.copy()
    for k in range(P):
        z[k] = z[k] / L[k, k]
        z[k + 1:] = z[k + 1:] - L[k + 1:, k] * z[k]
    for k in range(P - 1, -1, -1):
        z[k] = z[k] / L[k, k]
        z[:k] = z[:k] - L[k, :k] * z[k]
    return z


def lambda_min(G):
    """lambda_min(G) by inverse iteration on its Cholesky factor; -inf where G is not positive definite."""
    L = lower_factor(G)
    if L is None:
        return -math.inf
    v = np.full(G.shape[0], 1.0 / math.sqrt(G.shape[0]))
    mu = -math.inf
    for _ in range(SPECTRAL_CAP):
        w = _solve(L, v)
        nw = _norm(w)
        v = w / nw
        if nw - mu <= SPECTRAL_TOL * nw:
            break
        mu = nw
    return 1.0 / nw


def diagnostics(comp, gmax, itmax, lam, status):
    """RawResult.extra of a composite-family run, from either backend: the largest norm(Gamma), the
    most power iterations a step took, and lambda_min(Gamma) over its samples `lam` and at the end."""
    lam = [float(v) for v in lam]
    return {"gamma_norm_max": gmax if comp else math.nan, "gamma_iters_max": itmax,
            "gamma_min": min(lam) if lam else math.nan,
            "gamma_final_min": lam[-1] if (lam and status == OK) else math.nan}


def lambda_every(n_steps):
    return max(1, -(-n_steps // LAMBDA_SAMPLES))


def _law_update(G, J, beta, law, dt):
    """(Gamma_{n+1}, the Gamma theta_dot uses): Gamma + dt (beta Gamma - A A^T), A = Gamma Phi'^T."""
    A = [gamma_times(G, J[c]) for c in range(J.shape[0])]
    S = A[0][:, None] * A[0][None, :]
    for c in range(1, len(A)):
        S = S + A[c][:, None] * A[c][None, :]
    Gn = G + dt * (beta * G - S)
    return Gn, (Gn if law.gamma_first else G)


def simulate(p, watch=None):
    """Integrate Problem p (p.law set) by the reference code; never raises on divergence.

    watch(k, Gamma): called with Gamma_k at the start of every step k (the tests' invariants)."""
    law, plant = p.law, p.plant
    n, m, dt = plant.n, plant.m, p.dt
    sizes = tuple(int(s) for s in p.sizes)
    P = len(p.theta0)
    comp, obs = law.kind == COMPOSITE, law.kind in (COMPOSITE, OBSERVER)
    learn = p.net_on and law.kind in (TRADITIONAL, COMPOSITE)
    x, th = p.x0.copy(), p.theta0.copy()
    G = np.eye(P) * law.gamma0 if comp else None
    v = np.full(P, 1.0 / math.sqrt(P))
    gnorm, iters = abs(law.gamma0), 0
    if comp and law.power:
        gnorm, v, iters = spectral(G, v)
    rh, ig, fh = np.zeros(m), np.zeros(m), np.zeros(m)
    sums, counts = np.zeros((3, 2, m)), np.zeros(2)
    cols = columns(n, m)
    traj = np.full((n_samples(p), len(cols)), np.nan)
    snap = np.full((n_snaps(p), P), np.nan)
    every = snap_every(p)
    lam_every = lambda_every(p.n_steps)
    lam = []
    max_abs_u, proj_steps, rescaled, overshoot, status, stop = 0.0, 0, 0, 0.0, OK, p.n_steps
    gmax, itmax = gnorm, iters
    xd, xdd, f, u, acc, gu = (np.empty(n), np.empty(n), np.empty(n), np.empty(m), np.empty(m), np.empty(m))
    for k in range(p.n_steps + 1):
        t = k * dt
        nz = p.noise[k] if p.noise.shape[0] > 1 else p.noise[0]
        y = x + nz[disturbance.MEASURE] if p.noisy else x
        plant.xd(t, xd)
        plant.xd_dot(t, xdd)
        e = y[:m] - xd[:m]
        r = (y[m:] - xd[m:]) + p.alpha * e
        if k == 0:
            rh = r.copy()               # the observer starts at r(0): r_tilde(0) = 0, f_hat(0) = 0
        fhn = fh if law.fhat_lag else law.kf * (r - rh) + ig
        if p.net_on and law.kind != OBSERVER:
            phi, J = phi_and_jacobian(y, th, sizes, p.act_code)
        else:
            phi, J = np.zeros(m), None
        ff = fhn if law.kind == OBSERVER else phi
        if p.uncertain:
            plant.f_with(x, p.prm, f)
        else:
            plant.f(x, f)
        vv = xdd[m:] - ff - (p.alpha + p.ke) * r + (p.alpha * p.alpha - 1.0) * e - p.ks * np.sign(r)
        plant.mass(y, vv, u)
        if not math.isinf(p.u_max):
            u = np.array([disturbance.saturate(ui, p.u_max) for ui in u])
        et = x[:m] - xd[:m]            # the metrics' error: the true one
        if watch is not None and comp:
            watch(k, G)
        if k % every == 0:
            snap[k // every] = th
        if k % p.record_every == 0:
            traj[k // p.record_every] = np.concatenate(
                [[t], x, xd, et, f[n - m:], ff, u, [math.sqrt(dot(th, th))], [-1.0],
                 [gnorm if comp else math.nan], [_norm(f[n - m:] - fhn) if obs else math.nan], [math.nan]])
        if comp and (k % lam_every == 0 or k == p.n_steps):
            lam.append(lambda_min(G))
            if k % p.record_every == 0:
                traj[k // p.record_every, -1] = lam[-1]
        if k == p.n_steps:
            break
        phase = 0 if k < p.transient_steps else 1
        sums[0, phase] += et * et
        sums[1, phase] += (f[n - m:] - ff) ** 2
        sums[2, phase] += u * u
        counts[phase] += 1
        max_abs_u = max(max_abs_u, float(np.max(np.abs(u))))
        # the update laws, at (x_n, theta_n, Gamma_n)
        dth, Gn = None, None
        if learn:
            w = r + law.alpha3 * (fhn - phi) if comp else r
            q = J[0] * w[0]
            for c in range(1, m):
                q = q + J[c] * w[c]
            q = q - law.k_theta * th
            if comp:
                beta = law.beta0 * (1.0 - gnorm / law.kappa0)
                Gn, Gu = _law_update(G, J, beta, law, dt)
                dth = gamma_times(Gu, q)
                if not math.isinf(p.theta_bar):
                    dth, active = project(th, dth, p.theta_bar, gamma_times(Gu, th))
                    proj_steps += int(active)
            else:
                dth = law.gamma0 * q
                if not math.isinf(p.theta_bar):
                    dth, active = project(th, dth, p.theta_bar, law.gamma0 * th)
                    proj_steps += int(active)
        # the plant, and the torque it meets
        wt = u.copy()
        if p.dist_kind not in (disturbance.NONE, disturbance.WHITE):
            wt = wt + np.array([disturbance.value(p.dist_kind, p.dist_amp, p.dist_start, p.dist_freq, t, nz, i)
                                for i in range(m)])
        if p.uncertain:
            plant.mass_inv_with(x, p.prm, wt, acc)
        else:
            plant.mass_inv(x, wt, acc)
        dx = f.copy()
        dx[m:] = f[m:] + acc
        if obs:
            plant.mass_inv(y, u, gu)        # g u with the controller's g, at the state it sees
            rdot = gu - xdd[m:] + fhn + law.alpha2 * (r - rh) + p.alpha * (r - p.alpha * e)
            idot = (law.kf * law.alpha2 + 1.0) * (r - rh)
        xn = x + dt * dx
        if p.dist_kind == disturbance.WHITE:
            wn = np.empty(m)
            if p.uncertain:
                plant.mass_inv_with(x, p.prm, nz[disturbance.PROCESS, :m].copy(), wn)
            else:
                plant.mass_inv(x, nz[disturbance.PROCESS, :m].copy(), wn)
            xn[m:] = xn[m:] + wn
        x = xn
        if dth is not None:
            th = th + dt * dth
        if obs:
            rh = rh + dt * rdot
            ig = ig + dt * idot
            if law.fhat_lag:
                fh = law.kf * (r - rh) + ig
        if comp:
            G = Gn
            if law.power:
                gnorm, v, it = spectral(G, v)
                itmax = max(itmax, it)
            else:
                gnorm = gnorm + dt * (beta * gnorm)     # Gamma's step along an unexcited direction
            gmax = max(gmax, gnorm)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(th)) and math.isfinite(gnorm)
                and np.max(np.abs(x)) <= p.max_state):
            status, stop = DIVERGED, k + 1
            break
        if learn and not math.isinf(p.theta_bar):
            acted, excess = to_ball(th, p.theta_bar)
            if acted:
                rescaled += 1
                overshoot = max(overshoot, excess)
    plant.xd(stop * dt, xd)
    ef = 0.0
    for vi in (x - xd)[:m]:
        ef += vi * vi
    extra = diagnostics(comp, gmax, itmax, lam, status)
    return RawResult(status, stop, sums, counts, max_abs_u, proj_steps, rescaled, overshoot, stop, x.copy(),
                     th.copy(), float(math.sqrt(ef)), traj, 0.0, snap, 0.0, 0, extra)
