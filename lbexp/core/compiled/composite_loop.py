"""The composite family's closed loop, compiled: core/composite.py's reference, loop for loop.

Every sum runs in the reference's order (Gamma v over Gamma's rows, the bias row last, the outputs
in order), so the two agree to the bit (tests/test_composite.py). Gamma is updated in place: A =
Gamma Phi'^T is taken first, and theta_dot from the Gamma the law names (deviation.gamma_first)
before or after the update. Seed by seed (simulate.lanes): the cost is Gamma's P^2 passes, not the
network's.
"""

import math

import numpy as np
from numba import njit

from .. import disturbance, plants
from ..activations import act, dact
from ..projection import ON_SPHERE, dot

TOL = 4.0 * 2.220446049250313e-16      # composite.SPECTRAL_TOL
CAP = 200                              # composite.SPECTRAL_CAP
COMPOSITE, OBSERVER = 2, 3             # composite.LAWS


@njit(cache=True, nogil=True)
def _times(G, v, w):
    P = G.shape[0]
    for i in range(P):
        w[i] = 0.0
    for j in range(P):
        vj = v[j]
        for i in range(P):
            w[i] = w[i] + G[j, i] * vj


@njit(cache=True, nogil=True)
def _norm(w):
    s = 0.0
    for i in range(w.shape[0]):
        s += w[i] * w[i]
    return math.sqrt(s)


@njit(cache=True, nogil=True)
def spectral(G, v, w):
    """composite.spectral, in place on v: (||G||_2, iterations)."""
    mu, it = -math.inf, 0
    while it < CAP:
        _times(G, v, w)
        nw = _norm(w)
        it += 1
        if not nw > 0.0 or not math.isfinite(nw):
            return nw, it
        for i in range(v.shape[0]):
            v[i] = w[i] / nw
        if nw - mu <= TOL * nw:
            return nw, it
        mu = nw
    return mu, it


@njit(cache=True, nogil=True)
def lambda_min(G, L, s, v, w):
    """composite.lambda_min: Cholesky into L, then inverse iteration; -inf if G is not positive definite."""
    P = G.shape[0]
    for j in range(P):
        for i in range(j, P):
            s[i] = G[i, j]
        for k in range(j):
            ljk = L[j, k]
            for i in range(j, P):
                s[i] = s[i] - L[i, k] * ljk
        if not s[j] > 0.0:
            return -math.inf
        d = math.sqrt(s[j])
        L[j, j] = d
        for i in range(j + 1, P):
            L[i, j] = s[i] / d
    for i in range(P):
        v[i] = 1.0 / math.sqrt(P)
    mu, nw = -math.inf, 0.0
    for _ in range(CAP):
        for i in range(P):
            w[i] = v[i]
        for k in range(P):
            w[k] = w[k] / L[k, k]
            for i in range(k + 1, P):
                w[i] = w[i] - L[i, k] * w[k]
        for k in range(P - 1, -1, -1):
            w[k] = w[k] / L[k, k]
            for i in range(k):
                w[i] = w[i] - L[k, i] * w[k]
        nw = _norm(w)
        for i in range(P):
            v[i] = w[i] / nw
        if nw - mu <= TOL * nw:
            break
        mu = nw
    return 1.0 / nw


@njit(cache=True, nogil=True)
def _jacobian(x, th, sizes, off, code, acts, slopes, h, g, gn, J, phi):
    """composite.phi_and_jacobian: phi = Phi(x, theta), J = Phi' (m x P)."""
    nl = sizes.shape[0] - 1
    for i in range(sizes[0]):
        acts[0, i] = x[i]
    for j in range(nl):
        lin, lout, base = sizes[j], sizes[j + 1], off[j]
        for o in range(lout):
            h[o] = 0.0
        for i in range(lin):
            a = acts[j, i]
            for o in range(lout):
                h[o] = h[o] + th[base + i * lout + o] * a
        for o in range(lout):
            h[o] = h[o] + th[base + lin * lout + o]
        if j < nl - 1:
            for o in range(lout):
                a = act(code, h[o])
                acts[j + 1, o] = a
                slopes[j, o] = dact(code, h[o], a)
    m = sizes[nl]
    for c in range(m):
        phi[c] = h[c]
    if J.shape[0] == 0:
        return
    for c in range(m):
        for o in range(m):
            g[o] = 0.0
        g[c] = 1.0
        for j in range(nl - 1, -1, -1):
            lin, lout, base = sizes[j], sizes[j + 1], off[j]
            for i in range(lin + 1):
                ai = acts[j, i] if i < lin else 1.0
                for o in range(lout):
                    J[c, base + i * lout + o] = ai * g[o]
            if j > 0:
                for i in range(lin):
                    gn[i] = 0.0
                for o in range(lout):
                    go = g[o]
                    for i in range(lin):
                        gn[i] = gn[i] + th[base + i * lout + o] * go
                for i in range(lin):
                    g[i] = gn[i] * slopes[j - 1, i]


@njit(cache=True, nogil=True)
def _law_pass(G, J, A, q, th, dth, Gt, gamma_first, with_gt):
    """One pass over Gamma_n's rows: A = Gamma_n Phi'^T and, when theta_dot uses Gamma_n, Gamma_n q and
    Gamma_n theta; each entry summed over the rows in order (composite.gamma_times's order)."""
    P, m = G.shape[0], A.shape[0]
    after = gamma_first
    for i in range(P):
        for c in range(m):
            A[c, i] = 0.0
        dth[i] = 0.0
        Gt[i] = 0.0
    for j in range(P):
        for c in range(m):
            a = J[c, j]
            for i in range(P):
                A[c, i] = A[c, i] + G[j, i] * a
        if not after:
            qj, tj = q[j], th[j]
            for i in range(P):
                dth[i] = dth[i] + G[j, i] * qj
            if with_gt:
                for i in range(P):
                    Gt[i] = Gt[i] + G[j, i] * tj


@njit(cache=True, nogil=True)
def _gamma_pass(G, A, beta, dt, q, th, dth, Gt, gamma_first, with_gt):
    """Gamma_{n+1} = Gamma_n + dt (beta Gamma_n - A A^T) in place, row by row; when theta_dot uses
    Gamma_{n+1} (deviation.gamma_first), Gamma_{n+1} q and Gamma_{n+1} theta accumulated from each
    new row, in row order."""
    P, m = G.shape[0], A.shape[0]
    for i in range(P):
        if m == 2:
            a0, a1 = A[0, i], A[1, i]
            for j in range(P):
                G[i, j] = G[i, j] + dt * (beta * G[i, j] - (a0 * A[0, j] + a1 * A[1, j]))
        else:
            for j in range(P):
                sij = A[0, i] * A[0, j]
                for c in range(1, m):
                    sij = sij + A[c, i] * A[c, j]
                G[i, j] = G[i, j] + dt * (beta * G[i, j] - sij)
        if gamma_first:
            qi, ti = q[i], th[i]
            for j in range(P):
                dth[j] = dth[j] + G[i, j] * qi
            if with_gt:
                for j in range(P):
                    Gt[j] = Gt[j] + G[i, j] * ti


@njit(cache=True, nogil=True)
def _project(th, tau, theta_bar, Gt):
    """projection.project with gamma_theta = Gt, in place on tau. True where it acted."""
    tt = dot(th, th)
    if tt < theta_bar * theta_bar * ON_SPHERE:
        return False
    ttau = dot(th, tau)
    if ttau <= 0.0:
        return False
    c = ttau / dot(th, Gt)
    for i in range(tau.shape[0]):
        tau[i] = tau[i] - Gt[i] * c
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def run(plant_code, x0, theta0, sizes, off, code, kind, gamma0, kappa0, beta0, k_theta, alpha2, alpha3, kf,
        power, gamma_first, fhat_lag, net_on, alpha, kr, ks, theta_bar, dt, n_steps, record_every, transient_steps,
        max_state, noisy, noise, uncertain, prm, dist_kind, dist_amp, dist_start, dist_freq, u_max,
        every, lam_every, traj, snap, sums, counts, x, th, ints, floats, lam, halt):
    """The reference's simulate on arrays. x, th start as x(0), theta(0) and end as the last state;
    ints: status, stop, proj_steps, rescaled, iters_max, lambda samples; floats: max_abs_u,
    overshoot, gamma_norm_max, e_final."""
    n, nl = x.shape[0], sizes.shape[0] - 1
    m = sizes[nl]
    P = th.shape[0]
    comp, obs = kind == COMPOSITE, kind == COMPOSITE or kind == OBSERVER
    learn = net_on and (kind == 1 or kind == COMPOSITE)
    finite_bar = not math.isinf(theta_bar)
    Pg = P if comp else 1
    G = np.zeros((Pg, Pg))
    L = np.zeros((Pg, Pg)) if comp else G
    v, w, s = np.empty(Pg), np.empty(Pg), np.empty(Pg)
    for i in range(Pg):
        G[i, i] = gamma0
        v[i] = 1.0 / math.sqrt(P)
    gnorm, iters = abs(gamma0), 0
    if comp and power:
        gnorm, iters = spectral(G, v, w)
    width = 1
    for j in range(sizes.shape[0]):
        width = max(width, sizes[j] + 1)
    acts, slopes = np.zeros((nl + 1, width)), np.zeros((nl + 1, width))
    h, g, gn = np.zeros(width), np.zeros(width), np.zeros(width)
    J = np.zeros((m if learn else 0, P))
    phi, ff, fhn, rh, ig, fh = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    y, xd, xdd, f, dx = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    e, et, r, vv, u, wt, acc, gu, wq = (np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m),
                                        np.empty(m), np.empty(m), np.empty(m), np.empty(m))
    rdot, idot, wsum = np.empty(m), np.empty(m), np.empty(m)
    q, dth, Gt = np.zeros(P), np.zeros(P), np.zeros(P)
    A = np.zeros((m if comp else 0, Pg))
    max_abs_u, proj_steps, rescaled, overshoot, status, stop = 0.0, 0, 0, 0.0, 0, n_steps
    beta = 0.0
    gmax, itmax, n_lam = gnorm, iters, 0
    for k in range(n_steps + 1):
        if halt[0] != 0:
            status, stop = 2, k         # closed_loop.INTERRUPTED: host raises KeyboardInterrupt
            break
        t = k * dt
        row = k if noise.shape[0] > 1 else 0
        for i in range(n):
            y[i] = x[i] + noise[row, 1, i] if noisy else x[i]
        plants.xd(plant_code, t, xd)
        plants.xd_dot(plant_code, t, xdd)
        for i in range(m):
            e[i] = y[i] - xd[i]
            r[i] = (y[m + i] - xd[m + i]) + alpha * e[i]
        if k == 0:
            for i in range(m):
                rh[i] = r[i]
        for i in range(m):
            fhn[i] = fh[i] if fhat_lag else kf * (r[i] - rh[i]) + ig[i]
        if net_on and kind != OBSERVER:
            _jacobian(y, th, sizes, off, code, acts, slopes, h, g, gn, J, phi)
        else:
            for i in range(m):
                phi[i] = 0.0
        for i in range(m):
            ff[i] = fhn[i] if kind == OBSERVER else phi[i]
        if uncertain:
            plants.f_with(plant_code, x, prm, f)
        else:
            plants.f(plant_code, x, f)
        for i in range(m):
            vv[i] = (((xdd[m + i] - ff[i]) - (alpha + kr) * r[i]) + (alpha * alpha - 1.0) * e[i]) - ks * np.sign(r[i])
        plants.mass(plant_code, y, vv, u)
        if not math.isinf(u_max):
            for i in range(m):
                u[i] = disturbance.saturate(u[i], u_max)
        for i in range(m):
            et[i] = x[i] - xd[i]
        if k % every == 0:
            for i in range(P):
                snap[k // every, i] = th[i]
        if k % record_every == 0:
            rr = k // record_every
            traj[rr, 0] = t
            for i in range(n):
                traj[rr, 1 + i] = x[i]
                traj[rr, 1 + n + i] = xd[i]
            c0 = 1 + 2 * n
            fe = 0.0
            for i in range(m):
                traj[rr, c0 + i] = et[i]
                traj[rr, c0 + m + i] = f[n - m + i]
                traj[rr, c0 + 2 * m + i] = ff[i]
                traj[rr, c0 + 3 * m + i] = u[i]
                d = f[n - m + i] - fhn[i]
                fe += d * d
            c1 = c0 + 4 * m
            traj[rr, c1] = math.sqrt(dot(th, th))
            traj[rr, c1 + 1] = -1.0
            traj[rr, c1 + 2] = gnorm if comp else math.nan
            traj[rr, c1 + 3] = math.sqrt(fe) if obs else math.nan
        if comp and (k % lam_every == 0 or k == n_steps):
            lam[n_lam] = lambda_min(G, L, s, v.copy(), w)
            if k % record_every == 0:
                traj[k // record_every, traj.shape[1] - 1] = lam[n_lam]
            n_lam += 1
        if k == n_steps:
            break
        phase = 0 if k < transient_steps else 1
        for i in range(m):
            sums[0, phase, i] += et[i] * et[i]
            d = f[n - m + i] - ff[i]
            sums[1, phase, i] += d * d
            sums[2, phase, i] += u[i] * u[i]
            max_abs_u = max(max_abs_u, abs(u[i]))
        counts[phase] += 1.0
        if learn:
            for i in range(m):
                wq[i] = r[i] + alpha3 * (fhn[i] - phi[i]) if comp else r[i]
            for p_ in range(P):
                acc_q = J[0, p_] * wq[0]
                for c in range(1, m):
                    acc_q = acc_q + J[c, p_] * wq[c]
                q[p_] = acc_q - k_theta * th[p_]
            if comp:
                beta = beta0 * (1.0 - gnorm / kappa0)
                _law_pass(G, J, A, q, th, dth, Gt, gamma_first, finite_bar)
                _gamma_pass(G, A, beta, dt, q, th, dth, Gt, gamma_first, finite_bar)
                if finite_bar:
                    proj_steps += int(_project(th, dth, theta_bar, Gt))
            else:
                for p_ in range(P):
                    dth[p_] = gamma0 * q[p_]
                if finite_bar:
                    for p_ in range(P):
                        Gt[p_] = gamma0 * th[p_]
                    proj_steps += int(_project(th, dth, theta_bar, Gt))
        for i in range(m):
            wt[i] = u[i]
        if dist_kind != disturbance.NONE and dist_kind != disturbance.WHITE:
            for i in range(m):
                wt[i] = wt[i] + disturbance.value(dist_kind, dist_amp, dist_start, dist_freq, t, noise[row], i)
        if uncertain:
            plants.mass_inv_with(plant_code, x, prm, wt, acc)
        else:
            plants.mass_inv(plant_code, x, wt, acc)
        for i in range(n):
            dx[i] = f[i]
        for i in range(m):
            dx[m + i] = f[m + i] + acc[i]
        if obs:
            plants.mass_inv(plant_code, y, u, gu)
            for i in range(m):
                rdot[i] = (((gu[i] - xdd[m + i]) + fhn[i]) + alpha2 * (r[i] - rh[i])) + alpha * (r[i] - alpha * e[i])
                idot[i] = (kf * alpha2 + 1.0) * (r[i] - rh[i])
        if dist_kind == disturbance.WHITE:
            for i in range(m):
                wsum[i] = noise[row, 0, i]
            if uncertain:
                plants.mass_inv_with(plant_code, x, prm, wsum, acc)
            else:
                plants.mass_inv(plant_code, x, wsum, acc)
        for i in range(n):
            x[i] = x[i] + dt * dx[i]
        if dist_kind == disturbance.WHITE:
            for i in range(m):
                x[m + i] = x[m + i] + acc[i]
        if learn:
            for p_ in range(P):
                th[p_] = th[p_] + dt * dth[p_]
        if obs:
            for i in range(m):
                rh[i] = rh[i] + dt * rdot[i]
                ig[i] = ig[i] + dt * idot[i]
            if fhat_lag:
                for i in range(m):
                    fh[i] = kf * (r[i] - rh[i]) + ig[i]
        if comp:
            if power:
                gnorm, it = spectral(G, v, w)
                itmax = max(itmax, it)
            else:
                gnorm = gnorm + dt * (beta * gnorm)
            gmax = max(gmax, gnorm)
        ok = math.isfinite(gnorm)
        for i in range(n):
            ok = ok and math.isfinite(x[i]) and abs(x[i]) <= max_state
        for p_ in range(P):
            ok = ok and math.isfinite(th[p_])
        if not ok:
            status, stop = 1, k + 1
            break
        if learn and finite_bar:
            tt = dot(th, th)
            if tt > theta_bar * theta_bar:
                nrm = np.sqrt(tt)
                sc = theta_bar / nrm
                for p_ in range(P):
                    th[p_] = th[p_] * sc
                rescaled += 1
                overshoot = max(overshoot, nrm / theta_bar - 1.0)
    plants.xd(plant_code, stop * dt, xd)
    ef = 0.0
    for i in range(m):
        d = x[i] - xd[i]
        ef += d * d
    ints[0], ints[1], ints[2], ints[3], ints[4], ints[5] = status, stop, proj_steps, rescaled, itmax, n_lam
    floats[0], floats[1], floats[2], floats[3] = max_abs_u, overshoot, gmax, math.sqrt(ef)
