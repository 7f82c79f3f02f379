"""The right-hand side of the compiled closed loop at one point (t, x, theta_hat): the plant, the
control law, the network pass and the update law, as closed_loop.evaluate computes them, for
kernel._simulate's stages (rhs), and for the live seeds of a batch, lanes last, for batched._simulate's (rhs_batch)."""

import math

from numba import njit

from .. import plants
from ..disturbance import MEASURE, NONE, WHITE, saturate, value
from ..projection import ON_SPHERE
from . import calls, lanes, scalars, weights

NET_OFF, NET_ON, NET_FIXED = 0, 1, 2    # rhs's net_mode


@njit(cache=True, inline="always")
def net_mode_of(net_on, fixed):
    """rhs's net_mode for a run with or without a network whose weights are, or are no longer,
    known fixed (host.weights_fixed; a rescaled theta_hat is no longer known fixed)."""
    return NET_OFF if not net_on else (NET_FIXED if fixed else NET_ON)


@njit(cache=True, inline="always", error_model="numpy")
def rhs(f_fn, xd_fn, xdd_fn, net, plant_code, t, new_t, x, th, th2, masks, mi, gamma, sizes, bias, fpar,
         buf, delta0, xd, xdd, fx, e, u, out, dx, dth, net_mode, aux, nz):
    """dx, dth at (t, x, th) with ||th||^2 = th2 given (net: the address of the network pass).

    Fills e, fx, u, out = phi_hat; returns (whether the projection acted, whether the backward
    pass was skipped). net_mode: NET_OFF (the feedback baseline, network.enabled=false): no network,
    Phi_hat = 0 and dth left as it is (zero); NET_ON; NET_FIXED, a run whose weights cannot move
    (host.weights_fixed): the backward pass is skipped, and dth left as it is, wherever delta0 is
    finite, since dth = Phi'^T delta0 is then +-0 throughout and theta_hat + c dth = theta_hat bit
    for bit; a non-finite delta0 runs it, for the NaNs the reference gets.
    A second-order plant (n = 2 m network outputs): the tracked signal is r = e_dot + alpha e, the
    torque u = M(q) v (controller.filtered) and q_ddot = fx[m:] + M(q)^-1 u; aux holds r, v,
    M^-1 u and the measured state. nz: the step's row of the disturbance table (host.DPAR's
    fpar entries say what is on; core/disturbance.py). The gains come packed (fpar): a call of
    more than 30 arguments is not inlined."""
    ke, ks = fpar[scalars.F_KE], fpar[scalars.F_KS]
    theta_bar, alpha = fpar[scalars.F_THETA_BAR], fpar[scalars.F_ALPHA]
    kind, amp = int(fpar[scalars.F_DIST_KIND]), fpar[scalars.F_DIST_AMP]
    start, freq = fpar[scalars.F_DIST_START], fpar[scalars.F_DIST_FREQ]
    u_max, noisy, uncertain = fpar[scalars.F_U_MAX], fpar[scalars.F_NOISY] != 0.0, fpar[scalars.F_UNCERTAIN] != 0.0
    n = x.shape[0]
    m = out.shape[0]
    order = 1 if m == n else 2
    r, v, acc, y = aux[0], aux[1], aux[2], aux[3]
    if new_t:       # RK4's stages 2 and 3 share t + h/2: x_d and its derivative are already there
        xd_fn(plant_code, t, xd)
        xdd_fn(plant_code, t, xdd)
    if uncertain:
        plants.f_with(plant_code, x, fpar[scalars.PRM:], fx)
    else:
        f_fn(plant_code, x, fx)
    xm = x                                # what the controller sees
    if noisy:
        for i in range(n):
            y[i] = x[i] + nz[MEASURE, i]
        xm = y
    if order == 1:
        for i in range(n):
            buf[i] = xm[i]                # the input layer x_a
            e[i] = xm[i] - xd[i]
            delta0[i] = gamma * e[i]      # dth = Phi'^T (gamma e), which is Gamma Phi'^T e for Gamma = gamma I
    else:
        for i in range(n):
            buf[i] = xm[i]
        for i in range(m):
            e[i] = xm[i] - xd[i]
            r[i] = (xm[m + i] - xd[m + i]) + alpha * e[i]
            delta0[i] = gamma * r[i]
    if bias:
        buf[n] = 1.0
    backward = 1
    if net_mode != NET_OFF:
        if net_mode == NET_FIXED:
            backward = 0
            for i in range(m):
                if not math.isfinite(delta0[i]):
                    backward = 1
        calls.call_net(net, th, sizes, buf, masks, mi, delta0, out, dth, backward)
    else:
        for i in range(m):
            out[i] = 0.0
    additive = kind != NONE and kind != WHITE
    if order == 1:
        for i in range(n):
            sg = 1.0 if e[i] > 0.0 else (-1.0 if e[i] < 0.0 else 0.0)
            u[i] = saturate(xdd[i] - out[i] - ke * e[i] - ks * sg, u_max)
            dx[i] = fx[i] + u[i]
            if additive:
                dx[i] += value(kind, amp, start, freq, t, nz, i)
    else:
        for i in range(m):
            sg = 1.0 if r[i] > 0.0 else (-1.0 if r[i] < 0.0 else 0.0)
            v[i] = xdd[m + i] - out[i] - (alpha + ke) * r[i] + (alpha * alpha - 1.0) * e[i] - ks * sg
        plants.mass(plant_code, xm, v, u)         # the controller's M: nominal, at the state it sees
        for i in range(m):
            u[i] = saturate(u[i], u_max)
            v[i] = u[i] + value(kind, amp, start, freq, t, nz, i) if additive else u[i]   # the torque the arm meets
        true_mass_inv(plant_code, x, fpar, v, acc)
        for i in range(m):
            dx[i] = fx[i]
            dx[m + i] = fx[m + i] + acc[i]
    if noisy:
        for i in range(m):
            e[i] = x[i] - xd[i]           # the metrics' error is the true one
    active = False
    skipped = net_mode == NET_OFF or backward == 0
    if fpar[scalars.F_SIGMA] > 0.0 and not skipped:    # sigma-modification (closed_loop.evaluate)
        gs = gamma * fpar[scalars.F_SIGMA]
        for i in range(th.shape[0]):
            dth[i] = dth[i] - gs * th[i]
    # a skipped backward pass leaves dth = +-0: theta^T tau = +-0, and the projection cannot act
    if not skipped and th2 >= theta_bar * theta_bar * ON_SPHERE:
        ttau = weights.dot(th, dth)
        if ttau > 0.0:
            weights.remove(dth, th, ttau / th2)
            active = True
    return active, skipped


@njit(cache=True, inline="always", error_model="numpy")
def true_mass_inv(plant_code, x, fpar, w, out):
    """out = M(q)^-1 w of the true plant: fpar[scalars.PRM:] under disturbance.uncertainty, else nominal."""
    if fpar[scalars.F_UNCERTAIN] != 0.0:
        plants.mass_inv_with(plant_code, x, fpar[scalars.PRM:], w, out)
    else:
        plants.mass_inv(plant_code, x, w, out)


@njit(cache=True, inline="always", error_model="numpy")
def rhs_batch(f_fn, xd_fn, xdd_fn, net, plant_code, t, new_t, x, th, th2, masks, n_masks, mo, gamma, bias, ke, ks,
         theta_bar, live, scratch, net_mode, B, fpar, noise, kk, upd):
    """rhs for the live seeds of a batch: dx (B, n), dth (P B, lanes last); active[s] set
    where the projection acted; returns whether the backward pass was skipped (net_mode: kernel's).
    scratch: the arrays it fills, packed (a call of more than 30 arguments is one numba cannot
    inline); upd = (w0, kth, P, Q, sc, gn), the weights' update the backward pass writes
    (lanes.bwd_layer; dth is Q where the projection may act). noise[s, kk]: seed s's row of the
    disturbance table (first-order plants: no parameters, so no uncertainty)."""
    buf, delta0, xd, xdd, fx, e, u, out, dx, dth, ttau, coef, keep, active, xr, fr = scratch
    kind, amp = int(fpar[scalars.F_DIST_KIND]), fpar[scalars.F_DIST_AMP]
    start, freq = fpar[scalars.F_DIST_START], fpar[scalars.F_DIST_FREQ]
    u_max, noisy = fpar[scalars.F_U_MAX], fpar[scalars.F_NOISY] != 0.0
    additive = kind != NONE and kind != WHITE
    n = x.shape[1]
    if new_t:
        xd_fn(plant_code, t, xd)
        xdd_fn(plant_code, t, xdd)
    for s in range(B):
        if not live[s]:
            continue
        for i in range(n):              # through rows of its own: views x[s], fx[s] would be reference counted;
            xr[i] = x[s, i]             # fr holds the seed's own fx, as the single-seed kernel's fx does, for a
            fr[i] = fx[s, i]            # plant that leaves an entry of out unwritten
        f_fn(plant_code, xr, fr)
        for i in range(n):
            fx[s, i] = fr[i]
        for i in range(n):
            xi = x[s, i] + noise[s, kk, MEASURE, i] if noisy else x[s, i]     # what the controller sees
            buf[i * B + s] = xi
            e[s, i] = xi - xd[i]
            delta0[i * B + s] = gamma * e[s, i]
        if bias:
            buf[n * B + s] = 1.0
    backward = 1
    if net_mode != NET_OFF:
        if net_mode == NET_FIXED:      # rhs's rule, for the batch: skipped unless a live delta0 is not finite
            backward = 0
            for s in range(B):
                if live[s]:
                    for i in range(n):
                        if not math.isfinite(delta0[i * B + s]):
                            backward = 1
        w0, kth, Pu, Qu, sc, gn = upd
        calls.call_netb(net, th, buf, masks, n_masks, mo, delta0, out, w0, kth, Pu, Qu, sc, gn, backward)
    else:               # the feedback baseline: no network, Phi_hat = 0, dth stays zero
        for i in range(n * B):
            out[i] = 0.0
    skipped = net_mode == NET_OFF or backward == 0
    on = False
    for s in range(B):
        active[s] = False
        if not live[s]:
            continue
        for i in range(n):
            ei = e[s, i]
            sg = 1.0 if ei > 0.0 else (-1.0 if ei < 0.0 else 0.0)
            u[s, i] = saturate(xdd[i] - out[i * B + s] - ke * ei - ks * sg, u_max)
            dx[s, i] = fx[s, i] + u[s, i]
            if additive:
                dx[s, i] += value(kind, amp, start, freq, t, noise[s, kk], i)
            if noisy:
                e[s, i] = x[s, i] - xd[i]         # the metrics' error is the true one
        if not skipped and th2[s] >= theta_bar[s] * theta_bar[s] * ON_SPHERE:
            on = True
    if on:
        lanes.dot(th, dth, ttau, B)
        acting = False
        for s in range(B):
            keep[s] = 0.0
            coef[s] = 0.0
            if live[s] and th2[s] >= theta_bar[s] * theta_bar[s] * ON_SPHERE and ttau[s] > 0.0:
                keep[s] = 1.0
                coef[s] = ttau[s] / th2[s]
                active[s] = True
                acting = True
        if acting:
            lanes.remove(dth, th, coef, keep, B)
    return skipped
