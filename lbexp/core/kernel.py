"""The compiled closed loop: the maths of closed_loop.py in one numba kernel.

Same Problem in, same RawResult out; tested against the reference to 1e-12 where the dynamics
are well-conditioned. Differences from the reference are in how, never in what:
- the RK4 first stage at t_n also supplies the per-step metrics (the reference recomputes it);
- ||theta||^2 of each stage state is accumulated while that state is formed, and theta^T tau
  is only computed when the state is on or outside the ball;
- rows of V_j that feed a dropped neuron are skipped (their gradient is exactly zero).
Built-in plants are called through lbexp.core.plants' dispatchers by integer code (`pid`), so
one cached compilation serves them all; a user plant gets wrappers of its own, compiled per
process (numba cannot cache a kernel keyed on function arguments).
"""

import math
import time

import numpy as np
from numba import njit

from .activations import act, dact
from .projection import dot
from .closed_loop import DIVERGED, OK, RawResult, n_samples, traj_columns
from . import network, plants


@njit(cache=True, inline="always")
def _rhs(f_fn, xd_fn, xdd_fn, pid, t, x, th, th2, mask, gamma, sizes, off, code, bias, ke, ks, theta_bar,
         xa, zs, acts, dphis, delta, delta2, xd, xdd, fx, e, u, dx, dth):
    """dx, dth at (t, x, th) with ||th||^2 = th2 given. Fills e, fx, u; returns (phi_hat in zs, active)."""
    n = x.shape[0]
    nl = sizes.shape[0] - 1            # number of weight matrices, k + 1
    xd_fn(pid, t, xd)
    xdd_fn(pid, t, xdd)
    f_fn(pid, x, fx)
    for i in range(n):
        xa[i] = x[i]
        e[i] = x[i] - xd[i]
    if bias:
        xa[n] = 1.0
    # forward: acts[j] is the (masked) input to V_j, zs[j] = V_j^T acts[j]
    L0 = sizes[0]
    for a in range(L0):
        acts[0, a] = xa[a]
    for j in range(nl):
        La, Lb = sizes[j], sizes[j + 1]
        base = off[j]
        for b in range(Lb):
            zs[j, b] = 0.0
        for a in range(La):
            v = acts[j, a]
            if v != 0.0:
                row = base + a * Lb
                for b in range(Lb):
                    zs[j, b] += th[row + b] * v
        if j + 1 < nl:
            for a in range(Lb):
                if mask[j, a] != 0.0:
                    s = act(code, zs[j, a])
                    acts[j + 1, a] = s
                    dphis[j + 1, a] = dact(code, zs[j, a], s)
                else:
                    acts[j + 1, a] = 0.0
                    dphis[j + 1, a] = 0.0
    out = zs[nl - 1]
    for i in range(n):
        sg = 1.0 if e[i] > 0.0 else (-1.0 if e[i] < 0.0 else 0.0)
        u[i] = xdd[i] - out[i] - ke * e[i] - ks * sg
        dx[i] = fx[i] + u[i]
    # backward: dth = Phi'^T (gamma e), which is Gamma Phi'^T e for Gamma = gamma I
    for b in range(n):
        delta[b] = gamma * e[b]
    for j in range(nl - 1, -1, -1):
        La, Lb = sizes[j], sizes[j + 1]
        base = off[j]
        for a in range(La):
            v = acts[j, a]
            row = base + a * Lb
            if v == 0.0 and (j == 0 or dphis[j, a] == 0.0):   # a dropped neuron: nothing flows
                for b in range(Lb):
                    dth[row + b] = 0.0
                if j > 0:
                    delta2[a] = 0.0
                continue
            acc = 0.0
            for b in range(Lb):
                w = th[row + b]
                dth[row + b] = v * delta[b]
                acc += w * delta[b]
            if j > 0:
                delta2[a] = dphis[j, a] * acc
        if j > 0:
            for a in range(La):
                delta[a] = delta2[a]
    active = False
    if th2 >= theta_bar * theta_bar:
        ttau = dot(th, dth)
        if ttau > 0.0:
            c = ttau / th2
            for i in range(th.shape[0]):
                dth[i] -= th[i] * c
            active = True
    return out, active


@njit(cache=True)
def _simulate(f_fn, xd_fn, xdd_fn, pid, sizes, off, code, bias, x0, theta0, masks, period_steps, window_steps,
              gamma_values, gamma_steps, ke, ks, theta_bar, dt, n_steps, method, record_every,
              transient_steps, max_state, traj, sums, counts):
    n = x0.shape[0]
    P = theta0.shape[0]
    W = 0
    for s in sizes:
        W = max(W, s)
    nl = sizes.shape[0]
    xa, zs, acts, dphis = np.empty(W), np.empty((nl, W)), np.zeros((nl, W)), np.zeros((nl, W))
    delta, delta2 = np.empty(W), np.empty(W)
    xd, xdd, fx, e, u = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    x, xs, dx, kx = x0.copy(), np.empty(n), np.empty(n), np.empty(n)
    th, ths, dth, kth = theta0.copy(), np.empty(P), np.empty(P), np.empty(P)
    last_mask = masks.shape[0] - 1
    th2 = 0.0
    for i in range(P):
        th2 += th[i] * th[i]
    max_abs_u, proj_steps, evals, status, stop = 0.0, 0, 0, OK, n_steps
    gi = 0
    ncols = traj.shape[1]
    for k in range(n_steps + 1):
        t = k * dt
        mi = k // period_steps if k < window_steps else last_mask
        if k == n_steps:
            mi = last_mask
        mask = masks[mi]
        while gi < gamma_steps.shape[0] and k >= gamma_steps[gi]:
            gi += 1
        gamma = gamma_values[gi]
        phi_hat, active = _rhs(f_fn, xd_fn, xdd_fn, pid, t, x, th, th2, mask, gamma, sizes, off, code, bias, ke, ks,
                               theta_bar, xa, zs, acts, dphis, delta, delta2, xd, xdd, fx, e, u, dx, dth)
        if k % record_every == 0:
            r = k // record_every
            traj[r, 0] = t
            for i in range(n):
                traj[r, 1 + i] = x[i]
                traj[r, 1 + n + i] = xd[i]
                traj[r, 1 + 2 * n + i] = e[i]
                traj[r, 1 + 3 * n + i] = fx[i]
                traj[r, 1 + 4 * n + i] = phi_hat[i]
                traj[r, 1 + 5 * n + i] = u[i]
            traj[r, ncols - 2] = math.sqrt(th2)
            traj[r, ncols - 1] = mi if mi < last_mask else -1
        if k == n_steps:
            break
        phase = 0 if k < transient_steps else 1
        for i in range(n):
            sums[0, phase, i] += e[i] * e[i]
            d = fx[i] - phi_hat[i]
            sums[1, phase, i] += d * d
            sums[2, phase, i] += u[i] * u[i]
            max_abs_u = max(max_abs_u, abs(u[i]))
        counts[phase] += 1.0
        if active:
            proj_steps += 1
        if method == 0:  # forward Euler
            for i in range(n):
                x[i] += dt * dx[i]
            th2 = 0.0
            for i in range(P):
                th[i] += dt * dth[i]
                th2 += th[i] * th[i]
            evals += 1
        else:  # classical RK4: k1 is the evaluation above
            h2 = 0.5 * dt
            for stage in range(3):
                c = dt if stage == 2 else h2
                wgt = 1.0 if stage == 0 else 2.0
                for i in range(n):
                    if stage == 0:
                        kx[i] = dx[i]
                    else:
                        kx[i] += wgt * dx[i]
                    xs[i] = x[i] + c * dx[i]
                s2 = 0.0
                for i in range(P):
                    if stage == 0:
                        kth[i] = dth[i]
                    else:
                        kth[i] += wgt * dth[i]
                    v = th[i] + c * dth[i]
                    ths[i] = v
                    s2 += v * v
                ts = t + c
                _rhs(f_fn, xd_fn, xdd_fn, pid, ts, xs, ths, s2, mask, gamma, sizes, off, code, bias, ke, ks,
                     theta_bar, xa, zs, acts, dphis, delta, delta2, xd, xdd, fx, e, u, dx, dth)
            h6 = dt / 6.0
            for i in range(n):
                x[i] += h6 * (kx[i] + dx[i])
            th2 = 0.0
            for i in range(P):
                v = th[i] + h6 * (kth[i] + dth[i])
                th[i] = v
                th2 += v * v
            evals += 4
        bad = not math.isfinite(th2)
        for i in range(n):
            if not (abs(x[i]) <= max_state):   # also catches NaN
                bad = True
        if bad:
            status, stop = DIVERGED, k + 1
            break
    xd_fn(pid, stop * dt, xd)
    ef = 0.0
    for i in range(n):
        ef += (x[i] - xd[i]) ** 2
    return status, stop, max_abs_u, proj_steps, evals, x, th, math.sqrt(ef)


@njit(cache=True)
def _simulate_builtin(pid, sizes, off, code, bias, x0, theta0, masks, period_steps, window_steps, gamma_values,
                      gamma_steps, ke, ks, theta_bar, dt, n_steps, method, record_every, transient_steps, max_state,
                      traj, sums, counts):
    return _simulate(plants.f, plants.xd, plants.xd_dot, pid, sizes, off, code, bias, x0, theta0, masks,
                     period_steps, window_steps, gamma_values, gamma_steps, ke, ks, theta_bar, dt, n_steps, method,
                     record_every, transient_steps, max_state, traj, sums, counts)


def _user_wrappers(plant):
    uf, uxd, uxdd = plant.f, plant.xd, plant.xd_dot
    return (njit(lambda pid, x, out: uf(x, out)), njit(lambda pid, t, out: uxd(t, out)),
            njit(lambda pid, t, out: uxdd(t, out)))


def simulate(p):
    """Integrate Problem `p` with the compiled kernel; RawResult with wall_s of the loop alone."""
    n = p.plant.n
    traj = np.full((n_samples(p), len(traj_columns(n))), np.nan)
    sums, counts = np.zeros((3, 2, n)), np.zeros(2)
    off = network.offsets(tuple(int(s) for s in p.sizes))
    pid = plants.code(p.plant)
    args = (p.sizes, off, p.act_code, p.bias, p.x0, p.theta0, p.masks,
            max(p.period_steps, 1), p.window_steps, p.gamma_values, p.gamma_steps, p.ke, p.ks, p.theta_bar,
            p.dt, p.n_steps, p.method, p.record_every, p.transient_steps, p.max_state, traj, sums, counts)
    if pid >= 0:
        fn, args = _simulate_builtin, (pid,) + args
    else:
        fn, args = _simulate, _user_wrappers(p.plant) + (0,) + args
    compile_for(fn, args)
    t0 = time.perf_counter()
    status, stop, mau, ps, ev, x, th, ef = fn(*args)
    wall = time.perf_counter() - t0
    return RawResult(int(status), int(stop), sums, counts, float(mau), int(ps), int(ev), x, th, float(ef), traj, wall)


def compile_for(fn, args):
    """Compile (or load from the on-disk cache) outside the timed region, so wall_s excludes JIT."""
    from numba import typeof
    sig = tuple(typeof(a) for a in args)
    if sig not in fn.overloads:
        fn.compile(sig)
