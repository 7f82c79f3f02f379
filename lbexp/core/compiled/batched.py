"""The batched closed loop: B seeds of one configuration in lockstep, one seed per vector lane.

What differs between the seeds of one grid point is theta_hat(0), the dropout masks and the
projection radius (margin x ||theta_hat(0)||); everything else (plant, gains, schedule, solver)
is shared. So the network pass and the passes over the weights run for all B seeds at once as
vector code (lanes.py, codegen.batch_source), with arrays stored lanes last, while the plant,
the control law, the metrics and every decision (projection acting, divergence) stay per seed,
in the single-seed kernel's scalar code and order. Each seed therefore gets exactly the bits the
single-seed kernel gives it (tests/test_batch.py, numpy.array_equal).

A seed that diverges stops at its own step: its status, step, final state and e_final are
taken there, as kernel._simulate takes them, and its lane is then set to zero and ignored (no
more plant calls, samples or sums) while the others go on. x_d is shared: it depends on t alone.
"""

import math

import numpy as np
from numba import njit

from ..closed_loop import DIVERGED, INTERRUPTED, OK
from ..disturbance import PROCESS, WHITE
from ..dropout import mask_at, mask_column
from . import fusion, kernel, lanes, refs, rhs, scalars, weights


@njit(cache=True, inline="always", error_model="numpy")
def _simulate(f_fn, xd_fn, xdd_fn, net, plant_code, sizes, bias, x0, theta0, masks, sched, theta_bar,
              gamma_values, gamma_steps, fpar, ipar, buf, traj, sums, counts, halt, ires, fres, x_out, th_out, snap, noise,
              B):
    """kernel._simulate for B seeds. theta0 and masks lanes last (flat); x0 (B, n); theta_bar (B,).
    Per seed s: ires[s] = status, stop, proj_steps, rescaled, evals; fres[s] = max|u|, overshoot,
    e_final, and kernel._simulate's diag; x_out[s], th_out (lanes last) the final state; snap the
    theta_hat snapshots, each lanes last."""
    ke, ks, dt, max_state = fpar[scalars.F_KE], fpar[scalars.F_KS], fpar[scalars.F_DT], fpar[scalars.F_MAX_STATE]
    sat_thr = fpar[scalars.F_SAT_THRESHOLD]
    until_steps, n_steps, method = ipar[scalars.I_UNTIL_STEPS], ipar[scalars.I_N_STEPS], ipar[scalars.I_METHOD]
    record_every, snap_every = ipar[scalars.I_RECORD_EVERY], ipar[scalars.I_SNAP_EVERY]
    transient_steps = ipar[scalars.I_TRANSIENT_STEPS]
    net_on, fixed = ipar[scalars.I_NET_ON] != 0, ipar[scalars.I_FIXED] != 0
    net_mode = rhs.net_mode_of(net_on, fixed)
    n = x0.shape[1]
    PB = theta0.shape[0]
    P = PB // B
    depth, width = sizes.shape[0] - 2, sizes[1]
    n_masks = masks.shape[0] // (depth * width * B)
    last_mask = n_masks - 1
    delta0, out = np.empty(n * B), np.empty(n * B)
    xd, xdd = np.empty(n), np.empty(n)
    fx, e, u = np.empty((B, n)), np.empty((B, n)), np.empty((B, n))
    x, xs, dx, kx = x0.copy(), np.empty((B, n)), np.empty((B, n)), np.empty((B, n))
    th, ths, dth, kth = weights.empty(PB), weights.empty(PB), weights.empty(PB), weights.empty(PB)
    th[:] = theta0
    dth[:] = 0.0                       # stays zero without a network
    slopes = 0                         # the row where the hidden layers' phi' start in buf
    for j in range(sizes.shape[0]):
        slopes += sizes[j]
    slopes += sizes[0]
    th2, s2, ttau = np.empty(B), np.empty(B), np.empty(B)
    # Fused updates (lanes.bwd_layer writes a stage's weights in its backward pass, where the
    # projection cannot act): th2 is then not summed; nb bounds ||theta_hat|| instead, and the
    # norm itself is summed only where a decision needs it (stage_norm, _near and the step's end).
    junk, sc, gn, gprev, gsum = weights.empty(PB), np.zeros(3), np.zeros(B), np.zeros(B), np.zeros(B)
    nb, T2b, s2x = np.empty(B), np.empty(B), np.empty(B)
    exact = True                       # th2 holds ||theta_hat||^2 (else only nb bounds it)
    fuse_on = ipar[scalars.I_FUSE] != 0
    coef, keep = np.zeros(B), np.zeros(B)
    active, live = np.zeros(B, np.bool_), np.ones(B, np.bool_)
    lanes.dot(th, th, th2, B)
    fusion.norm_bounds(th2, nb)
    max_abs_u, overshoot = np.zeros(B), np.zeros(B)
    proj_steps, rescaled, evals = np.zeros(B, np.int64), np.zeros(B, np.int64), np.zeros(B, np.int64)
    xr, fr = np.empty(n), np.empty(n)
    kept, flat = np.zeros(B), np.zeros(B)
    # From here on every array is a borrowed view (refs.py): counting references to them inside the
    # steps cost half the feedback-only run. held owns the arrays allocated here until refs.release.
    held = (delta0, out, xd, xdd, fx, e, u, x, xs, dx, kx, th, ths, dth, kth, th2, s2, ttau, junk, sc, gn, gprev,
            gsum, nb, T2b, s2x, coef, keep, active, live, max_abs_u, overshoot, proj_steps, rescaled, evals, xr, fr, kept, flat)
    b = refs.borrowed
    delta0, out, xd, xdd, fx, e, u = b(delta0), b(out), b(xd), b(xdd), b(fx), b(e), b(u)
    x, xs, dx, kx, th, ths, dth, kth = b(x), b(xs), b(dx), b(kx), b(th), b(ths), b(dth), b(kth)
    th2, s2, ttau, junk, sc, gn, gprev, gsum = b(th2), b(s2), b(ttau), b(junk), b(sc), b(gn), b(gprev), b(gsum)
    nb, T2b, s2x, coef, keep, active, live = b(nb), b(T2b), b(s2x), b(coef), b(keep), b(active), b(live)
    max_abs_u, overshoot, proj_steps, rescaled, evals = b(max_abs_u), b(overshoot), b(proj_steps), b(rescaled), b(evals)
    xr, fr, kept, flat = b(xr), b(fr), b(kept), b(flat)
    # the arguments: the caller owns them
    sizes, masks, sched, theta_bar, gamma_values, gamma_steps = b(sizes), b(masks), b(sched), b(theta_bar), \
        b(gamma_values), b(gamma_steps)
    fpar, ipar, buf, traj, sums, counts, halt = b(fpar), b(ipar), b(buf), b(traj), b(sums), b(counts), b(halt)
    ires, fres, x_out, th_out, snap, noise = b(ires), b(fres), b(x_out), b(th_out), b(snap), b(noise)
    scratch = (buf, delta0, xd, xdd, fx, e, u, out, dx, dth, ttau, coef, keep, active, xr, fr)
    n_live = B
    white = int(fpar[scalars.F_DIST_KIND]) == WHITE
    gi = 0
    h2 = 0.5 * dt
    ncols = traj.shape[2]
    for k in range(n_steps + 1):
        if k % kernel.HALT_POLL == 0 and halt[0] != 0:
            for s in range(B):
                if live[s]:
                    ires[s, 0], ires[s, 1] = INTERRUPTED, k
            return
        t = k * dt
        mi = mask_at(k, sched, until_steps, n_steps, last_mask)
        mo = mi * depth * width * B
        while gi < gamma_steps.shape[0] and k >= gamma_steps[gi]:
            gi += 1
        gamma = gamma_values[gi]
        kk = k if noise.shape[1] > 1 else 0
        # One call site of rhs.rhs_batch for RK4's four stages (Euler's one): it is inlined, plant dispatch
        # and all, so a second site would double the loop's code and its compilation. Stage 0 is
        # the evaluation at t_n, which also gives the step's samples and sums.
        if k % record_every == 0 and not exact:     # the sample's ||theta_hat||, summed
            lanes.dot(th, th, th2, B)
            fusion.norm_bounds(th2, nb)
            exact = True
        if k % snap_every == 0:     # before the stages: a fused Euler step writes theta_hat in its backward pass
            r0 = (k // snap_every) * PB
            for i in range(P):
                for s in range(B):
                    if live[s]:
                        snap[r0 + i * B + s] = th[i * B + s]
        moved = not fixed           # kernel._simulate's rule, for the batch
        fused = False               # whether the last stage's backward pass wrote this one's weights
        for s in range(B):
            gsum[s] = 0.0
        for st in range(1 if method == 0 else 4):
            if st == 0:
                X, TH, ts, new_t = x, th, t, True
                T2, t2_exact = fusion.stage_norm(th2, exact, nb, gprev, 0.0, T2b)
            else:
                c = dt if st == 3 else h2
                # kernel.stage_state's arithmetic, indexed in place: a view x[s] a seed and stage
                # costs an atomic reference count each way, more than the arithmetic
                for s in range(B):
                    for i in range(n):
                        kx[s, i] = dx[s, i] if st == 1 else kx[s, i] + 2.0 * dx[s, i]
                        xs[s, i] = x[s, i] + c * dx[s, i]
                if fused:
                    TH = ths
                    T2, t2_exact = fusion.stage_norm(th2, False, nb, gprev, c, T2b)
                elif moved:
                    lanes.rk4_stage(th, dth, kth, ths, s2, c, st == 1, B)
                    TH, T2, t2_exact = ths, s2, True
                else:
                    TH = th
                    T2, t2_exact = fusion.stage_norm(th2, exact, nb, gprev, 0.0, T2b)
                X, ts, new_t = xs, t + c, st != 2     # stages 1 and 2 share t + h/2
            near = fusion.may_act(T2, theta_bar, live, B)
            if near and not t2_exact:      # a bound could not rule the projection out: the norm itself
                lanes.dot(TH, TH, s2x, B)
                T2 = s2x
                near = fusion.may_act(T2, theta_bar, live, B)
                if st == 0:                # TH is theta_hat: keep its norm, and bound from it, not from the
                    for s in range(B):     # drifting bound (refreshed otherwise only at the samples)
                        th2[s] = s2x[s]
                    fusion.norm_bounds(th2, nb)
                    exact = True
            # the last sample's evaluation updates nothing; a fixed run's weights take kernel._simulate's path
            fuse = fuse_on and not fixed and k < n_steps and not near
            if fuse:
                upd = fusion.fuse_mode(th, kth, ths, junk, dth, sc, gn, method, st, h2, dt)
            else:
                upd = fusion.plain_mode(th, kth, junk, dth, sc, gn)
            skipped = rhs.rhs_batch(f_fn, xd_fn, xdd_fn, net, plant_code, ts, new_t, X, TH, T2, masks, n_masks, mo, gamma, bias,
                           ke, ks, theta_bar, live, scratch, net_mode, B, fpar, noise, kk, upd)
            if not skipped:
                w = 2.0 if st == 1 or st == 2 else 1.0
                for s in range(B):
                    gprev[s] = math.sqrt(gn[s])
                    gsum[s] += w * gprev[s]
            fused = fuse
            moved = kernel.frozen_stage(fixed, skipped, moved, kth, dth)
            if st > 0:
                continue
            if k % record_every == 0:
                r = k // record_every
                for s in range(B):
                    if not live[s]:
                        continue
                    traj[s, r, 0] = t
                    for i in range(n):
                        traj[s, r, 1 + i] = x[s, i]
                        traj[s, r, 1 + n + i] = xd[i]
                        traj[s, r, 1 + 2 * n + i] = e[s, i]
                        traj[s, r, 1 + 3 * n + i] = fx[s, i]
                        traj[s, r, 1 + 4 * n + i] = out[i * B + s]
                        traj[s, r, 1 + 5 * n + i] = u[s, i]
                    traj[s, r, ncols - 2] = math.sqrt(th2[s])
                    traj[s, r, ncols - 1] = mask_column(mi, last_mask)
            if k == n_steps:
                break
            phase = 0 if k < transient_steps else 1
            if net_on:          # kernel._simulate's share of flat slopes, all seeds at once
                # (a neuron's B masks and slopes are adjacent; a seed's neurons lie B apart, and were
                # gathered one by one: a quarter of the loop's time)
                lanes.flat_counts(masks, mo // B, buf, slopes, depth * width, sat_thr, kept, flat, B)
                for s in range(B):
                    if live[s] and kept[s] > 0.0:
                        fres[s, 3] += flat[s] / kept[s]
                        fres[s, 4] += 1.0
            for s in range(B):
                if not live[s]:
                    continue
                for i in range(n):
                    sums[s, 0, phase, i] += e[s, i] * e[s, i]
                    d = fx[s, i] - out[i * B + s]
                    sums[s, 1, phase, i] += d * d
                    sums[s, 2, phase, i] += u[s, i] * u[s, i]
                    max_abs_u[s] = max(max_abs_u[s], abs(u[s, i]))
                counts[s, phase] += 1.0
                if active[s]:
                    proj_steps[s] += 1
        if k == n_steps:
            break
        if method == 0:  # forward Euler
            for s in range(B):
                if live[s]:
                    for i in range(n):
                        x[s, i] += dt * dx[s, i]
                    evals[s] += 1
            if fused:
                fusion.step_bounds(nb, gsum, dt)
                exact = False
            elif moved:
                lanes.euler_step(th, dth, th2, dt, B)
                fusion.norm_bounds(th2, nb)
                exact = True
        else:  # classical RK4: k1 was stage 0
            h6 = dt / 6.0
            for s in range(B):
                if live[s]:
                    for i in range(n):
                        x[s, i] += h6 * (kx[s, i] + dx[s, i])
                    evals[s] += 4
            if fused:
                fusion.step_bounds(nb, gsum, h6)
                exact = False
            elif moved:
                lanes.rk4_final(th, kth, dth, th2, h6, B)
                fusion.norm_bounds(th2, nb)
                exact = True
        if white:        # Euler-Maruyama, after the deterministic step, as kernel._simulate
            for s in range(B):
                if live[s]:
                    for i in range(n):
                        x[s, i] += noise[s, k, PROCESS, i]
        if not exact:       # the norm itself where its bound cannot rule out divergence or the ball's edge
            for s in range(B):
                if live[s] and not (nb[s] < fusion.FINITE_NORM and nb[s] < theta_bar[s]):
                    exact = True
            if exact:
                lanes.dot(th, th, th2, B)
                fusion.norm_bounds(th2, nb)
        scaling = False
        for s in range(B):
            if not live[s]:
                continue
            bad = exact and not math.isfinite(th2[s])
            for i in range(n):
                if not (abs(x[s, i]) <= max_state):   # also catches NaN
                    bad = True
            if bad:
                ires[s, 0], ires[s, 1] = DIVERGED, k + 1
                _finish(xd_fn, plant_code, (k + 1) * dt, x, th, s, B, P, xd, x_out, th_out, fres)
                live[s] = False
                n_live -= 1
                for i in range(n):            # a silent lane: finite, and no plant call sees it again
                    x[s, i] = 0.0
                for i in range(P):
                    th[i * B + s] = 0.0
                th2[s], nb[s] = 0.0, 0.0
                continue
            keep[s] = 0.0
            if exact and th2[s] > theta_bar[s] * theta_bar[s]:     # the discrete projection (projection.to_ball)
                norm = math.sqrt(th2[s])
                coef[s] = theta_bar[s] / norm
                keep[s] = 1.0
                scaling = True
                rescaled[s] += 1
                overshoot[s] = max(overshoot[s], norm / theta_bar[s] - 1.0)
        if scaling:
            fixed = False                        # rescaled: no longer known fixed
            net_mode = rhs.net_mode_of(net_on, fixed)
            lanes.scale(th, s2, coef, keep, B)
            for s in range(B):
                if keep[s] != 0.0:
                    th2[s] = s2[s]
            fusion.norm_bounds(th2, nb)
        if n_live == 0:
            break
    for s in range(B):
        if live[s]:
            ires[s, 0], ires[s, 1] = OK, n_steps
            _finish(xd_fn, plant_code, n_steps * dt, x, th, s, B, P, xd, x_out, th_out, fres)
    for s in range(B):
        ires[s, 2], ires[s, 3], ires[s, 4] = proj_steps[s], rescaled[s], evals[s]
        fres[s, 0], fres[s, 1] = max_abs_u[s], overshoot[s]
    refs.release(held)


@njit(cache=True, inline="always", error_model="numpy")
def _finish(xd_fn, plant_code, t, x, th, s, B, P, xd, x_out, th_out, fres):
    """Seed s's final state and e_final at time t, as kernel._simulate computes them."""
    xd_fn(plant_code, t, xd)
    ef = 0.0
    for i in range(x.shape[1]):
        x_out[s, i] = x[s, i]
        ef += (x[s, i] - xd[i]) ** 2
    fres[s, 2] = math.sqrt(ef)
    for i in range(P):
        th_out[i * B + s] = th[i * B + s]
