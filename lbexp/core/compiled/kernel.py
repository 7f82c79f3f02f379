"""The compiled closed loop: the maths of closed_loop.py in one numba kernel.

Same Problem in, same RawResult out, bit for bit (numpy.array_equal in tests/test_kernel.py and
tests/test_plants.py). This module holds the compiled code only; host.simulate runs it from
Python. Differences from the reference are in how, never in what:
- the network pass is code generated for the network's shape (codegen.py, compiled and cached
  by jitcache.py), and the passes over the weight vector (RK4 stages, sums of squares, the
  projection) are explicit vector code (weights.py), both in the reference's order of
  operations;
- the RK4 first stage at t_n also supplies the per-step metrics (the reference recomputes it),
  and stages 2 and 3, which share t + h/2, evaluate x_d once;
- theta^T tau is only computed when the state is on or outside the ball.
The loop itself does not depend on the network's shape: it calls the generated pass through
its address (call_net), so it is compiled once per machine, and a new shape costs only the
compilation of its network pass. Built-in plants are called through lbexp.core.plants'
dispatchers by integer code (`plant_code`); user plants share one more loop, which calls a plant's
functions through the address it gets as plant_code (calls.plant_f), so a new plant compiles only
its own functions.
"""

import math

import numpy as np
from numba import njit

from ..closed_loop import DIVERGED, INTERRUPTED, OK
from ..disturbance import PROCESS, WHITE
from ..dropout import mask_at, mask_column
from . import scalars, weights
from .rhs import net_mode_of, rhs, true_mass_inv


@njit(cache=True, inline="always", error_model="numpy")
def stage_state(x, dx, kx, xs, c, first):
    """An RK4 stage's state, x + c dx, and the running sum kx of the stages' dx (k1 + 2 k2 + 2 k3),
    for one seed (batched._simulate writes the same arithmetic indexed in place, without views)."""
    for i in range(x.shape[0]):
        kx[i] = dx[i] if first else kx[i] + 2.0 * dx[i]
        xs[i] = x[i] + c * dx[i]


# The loop looks at its halt flag every HALT_POLL steps: a few ms at the paper's size, and a
# load every 1024 steps costs nothing measurable.
HALT_POLL = 1024


# inline="always": numba inlines the loop into the generated simulate_builtin (and each
# simulate_user), so the plant dispatchers handed to it are resolved at compile time;
# called, they would be passed as object pointers, which numba refuses to cache ("dynamic
# globals"). The network pass arrives as an address (call_net), not as a dispatcher.
@njit(cache=True, inline="always")
def frozen_stage(fixed, skipped, moved, kth, dth):
    """Whether theta_hat has moved, after an RK4 stage of a run whose weights may stay fixed
    (calls.weights_fixed): the first stage whose pass ran zeroes kth, what the skipped stages'
    dth = +-0 would have summed to; a skipped stage after it zeroes its own dth. The step
    bookkeeping both loops share (batched._simulate calls it for the batch)."""
    if fixed:
        if not skipped and not moved:
            kth[:] = 0.0
            return True
        if skipped and moved:
            dth[:] = 0.0
    return moved


@njit(cache=True, inline="always", error_model="numpy")
def _simulate(f_fn, xd_fn, xdd_fn, net, plant_code, sizes, bias, x0, theta0, masks, sched,
              gamma_values, gamma_steps, fpar, ipar, buf, traj, sums, counts, halt, snap, diag, noise):
    """The loop; buf is net()'s scratch, codegen.buffer_size(sizes) long; it returns as
    INTERRUPTED at the first multiple of HALT_POLL steps after halt[0] is set. snap[r] takes
    theta_hat at every snap_every-th step; diag = (sum over steps of the share of the hidden
    neurons in force whose slope is below sat_threshold, the number of those steps)."""
    theta_bar, dt = fpar[scalars.F_THETA_BAR], fpar[scalars.F_DT]
    max_state, sat_thr = fpar[scalars.F_MAX_STATE], fpar[scalars.F_SAT_THRESHOLD]
    until_steps, n_steps, method = ipar[scalars.I_UNTIL_STEPS], ipar[scalars.I_N_STEPS], ipar[scalars.I_METHOD]
    record_every, snap_every = ipar[scalars.I_RECORD_EVERY], ipar[scalars.I_SNAP_EVERY]
    transient_steps = ipar[scalars.I_TRANSIENT_STEPS]
    net_on, fixed = ipar[scalars.I_NET_ON] != 0, ipar[scalars.I_FIXED] != 0
    net_mode = net_mode_of(net_on, fixed)
    n = x0.shape[0]
    m = sizes[sizes.shape[0] - 1]      # the network's outputs: n, or n / 2 for a second-order plant
    P = theta0.shape[0]
    delta0, out = np.empty(m), np.empty(m)
    xd, xdd, fx, e, u = np.empty(n), np.empty(n), np.empty(n), np.empty(m), np.empty(m)
    aux = np.empty((4, n))
    white, wn, wacc, v2 = int(fpar[scalars.F_DIST_KIND]) == WHITE, np.zeros(n), np.empty(m), np.empty(m)
    x, xs, dx, kx = x0.copy(), np.empty(n), np.empty(n), np.empty(n)
    th, ths, dth, kth = weights.empty(P), weights.empty(P), weights.empty(P), weights.empty(P)
    th[:] = theta0
    dth[:] = 0.0                       # stays zero without a network
    last_mask = masks.shape[0] - 1
    slopes = 0                         # where the hidden layers' phi' start in buf (codegen.source)
    for j in range(sizes.shape[0]):
        slopes += sizes[j]
    slopes += sizes[0]
    th2 = weights.dot(th, th)
    max_abs_u, proj_steps, evals, status, stop = 0.0, 0, 0, OK, n_steps
    rescaled, overshoot = 0, 0.0
    gi = 0
    ncols = traj.shape[1]
    h2 = 0.5 * dt
    for k in range(n_steps + 1):
        if k % HALT_POLL == 0 and halt[0] != 0:
            status, stop = INTERRUPTED, k
            break
        t = k * dt
        mi = mask_at(k, sched, until_steps, n_steps, last_mask)
        while gi < gamma_steps.shape[0] and k >= gamma_steps[gi]:
            gi += 1
        gamma = gamma_values[gi]
        nz = noise[k] if noise.shape[0] > 1 else noise[0]
        # One call site of rhs for RK4's four stages (Euler's one), as in batched._simulate: it is
        # inlined, plant dispatch and all, so a second site would double the loop's code and its
        # compilation. Stage 0 is the evaluation at t_n, which also gives the step's samples and sums.
        # moved: whether theta_hat's stages differ from theta_hat in this step. Where the weights
        # cannot move (fixed), they do not until a stage runs its backward pass (a non-finite delta0),
        # so the passes over the weights are skipped until then.
        moved = not fixed
        for st in range(1 if method == 0 else 4):
            if st == 0:
                X, TH, T2, ts, new_t = x, th, th2, t, True
            else:
                c = dt if st == 3 else h2
                stage_state(x, dx, kx, xs, c, st == 1)
                if moved:
                    T2 = weights.rk4_stage(th, dth, kth, ths, c, st == 1)
                    TH = ths
                else:               # theta_hat + c (+-0) = theta_hat, bit for bit
                    TH, T2 = th, th2
                X, ts, new_t = xs, t + c, st != 2      # stages 1 and 2 share t + h/2
            acted, skipped = rhs(f_fn, xd_fn, xdd_fn, net, plant_code, ts, new_t, X, TH, T2, masks, mi, gamma, sizes,
                                  bias, fpar, buf, delta0, xd, xdd, fx, e, u, out, dx, dth, net_mode, aux, nz)
            moved = frozen_stage(fixed, skipped, moved, kth, dth)
            if st > 0:
                continue
            if k % snap_every == 0:
                row = k // snap_every
                for i in range(P):
                    snap[row, i] = th[i]
            if k % record_every == 0:
                row = k // record_every
                traj[row, 0] = t
                for i in range(n):
                    traj[row, 1 + i] = x[i]
                    traj[row, 1 + n + i] = xd[i]
                for i in range(m):
                    traj[row, 1 + 2 * n + i] = e[i]
                    traj[row, 1 + 2 * n + m + i] = fx[n - m + i]
                    traj[row, 1 + 2 * n + 2 * m + i] = out[i]
                    traj[row, 1 + 2 * n + 3 * m + i] = u[i]
                traj[row, ncols - 2] = math.sqrt(th2)
                traj[row, ncols - 1] = mask_column(mi, last_mask)
            if k == n_steps:
                break
            if net_on:
                kept, flat, off = 0, 0, slopes
                for j in range(1, sizes.shape[0] - 1):
                    for c in range(sizes[j]):
                        if masks[mi, j - 1, c] != 0.0:
                            kept += 1
                            if abs(buf[off + c]) < sat_thr:
                                flat += 1
                    off += sizes[j]
                if kept > 0:
                    diag[0] += flat / kept
                    diag[1] += 1.0
            phase = 0 if k < transient_steps else 1
            for i in range(m):
                sums[0, phase, i] += e[i] * e[i]
                d = fx[n - m + i] - out[i]
                sums[1, phase, i] += d * d
                sums[2, phase, i] += u[i] * u[i]
                max_abs_u = max(max_abs_u, abs(u[i]))
            counts[phase] += 1.0
            if acted:
                proj_steps += 1
            if white:        # Euler-Maruyama: B(x_n) A sqrt(dt) xi_n, added after the deterministic step
                if m == n:
                    for i in range(n):
                        wn[i] = nz[PROCESS, i]
                else:
                    for i in range(m):
                        v2[i] = nz[PROCESS, i]
                    true_mass_inv(plant_code, x, fpar, v2, wacc)
                    for i in range(m):
                        wn[n - m + i] = wacc[i]
        if k == n_steps:
            break
        if method == 0:  # forward Euler
            for i in range(n):
                x[i] += dt * dx[i]
            if moved:
                th2 = weights.euler_step(th, dth, dt)
            evals += 1
        else:  # classical RK4: k1 was stage 0
            h6 = dt / 6.0
            for i in range(n):
                x[i] += h6 * (kx[i] + dx[i])
            if moved:
                th2 = weights.rk4_final(th, kth, dth, h6)
            evals += 4
        if white:
            for i in range(n):
                x[i] += wn[i]
        bad = not math.isfinite(th2)
        for i in range(n):
            if not (abs(x[i]) <= max_state):   # also catches NaN
                bad = True
        if bad:
            status, stop = DIVERGED, k + 1
            break
        if th2 > theta_bar * theta_bar:     # the discrete projection (projection.to_ball)
            norm = math.sqrt(th2)
            th2 = weights.scale(th, theta_bar / norm)
            fixed = False                        # rescaled: no longer known fixed
            net_mode = net_mode_of(net_on, fixed)
            rescaled += 1
            overshoot = max(overshoot, norm / theta_bar - 1.0)
    xd_fn(plant_code, stop * dt, xd)
    ef = 0.0
    for i in range(m):
        ef += (x[i] - xd[i]) ** 2
    return status, stop, max_abs_u, proj_steps, rescaled, overshoot, evals, x, th, math.sqrt(ef)
