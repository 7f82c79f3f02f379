"""The readable reference closed loop: the paper's equations in numpy, one function each.

This is the oracle the compiled kernel (kernel.py) is tested against; both fill the same
RawResult. Per-step quantities (e, f - Phi_hat, u, projection activity) are taken at the start
of each step, t_n, with the mask and learning gain that hold during that step.
"""

import math
from dataclasses import dataclass

import numpy as np

from ..status import BY_CODE
from . import disturbance, dropout, resnet
from .activations import MAX_SLOPE
from .controller import control, filtered
from .integrate import METHODS, STEP
from .projection import dot, project, to_ball

# the stop codes the loops set (ints: the compiled loops set them too); status.BY_CODE names them
OK, DIVERGED, INTERRUPTED = 0, 1, 2
STATUS = BY_CODE


@dataclass(frozen=True)
class RawResult:
    """What one simulation leaves, before metrics are derived.

    sums: (3, 2, m) sums over steps of e_i^2, (f - Phi_hat)_i^2 and u_i^2, for the transient
    (index 0) and steady (1) steps; counts: (2,) steps in each; traj: (n_samples, n_cols) with
    the columns of `traj_columns(n, m)`.
    """
    status: int
    stop_step: int
    sums: np.ndarray
    counts: np.ndarray
    max_abs_u: float
    proj_steps: int            # steps at whose start the continuous projection acted
    rescaled_steps: int        # steps after which the discrete projection scaled theta_hat back
    overshoot: float           # max of ||theta_hat|| / theta_bar - 1 before those rescalings
    rhs_evals: int
    x_final: np.ndarray
    theta_final: np.ndarray
    e_final: float
    traj: np.ndarray
    wall_s: float = 0.0
    snap: np.ndarray = None    # (n_snaps, P): theta_hat every snap_every steps (NaN after a divergence)
    sat_sum: float = 0.0       # sum over steps of the share of hidden neurons in force with a flat slope
    sat_steps: int = 0         # steps counted in sat_sum (those with a network and a neuron in force)
    extra: dict = None         # the composite family's own diagnostics (core/composite.py)


def traj_columns(n, m=None):
    """The trajectory's columns for n states and m outputs (m = n for a first-order plant): e, f,
    phi_hat and u have m components (for a second-order plant: q - q_d, q_ddot's drift, its
    estimate, the torque)."""
    m = n if m is None else m
    cols = ["t"]
    for name, k in (("x", n), ("x_d", n), ("e", m), ("f", m), ("phi_hat", m), ("u", m)):
        cols += [f"{name}{i + 1}" for i in range(k)]
    return cols + ["theta_norm", "mask"]


def n_samples(p):
    return p.n_steps // p.record_every + 1


# the learning diagnostics' grid: at most this many intervals, on trajectory samples
SNAP_INTERVALS = 100
# a hidden neuron is saturated where |phi'| is below this share of the activation's largest slope
SAT_SHARE_OF_MAX = 1e-6


def snap_every(p):
    """Steps between theta_hat snapshots: every m-th trajectory sample, at most SNAP_INTERVALS intervals."""
    return p.record_every * max(1, -(-(n_samples(p) - 1) // SNAP_INTERVALS))


def n_snaps(p):
    return p.n_steps // snap_every(p) + 1


def sat_threshold(code):
    return SAT_SHARE_OF_MAX * MAX_SLOPE[int(code)]


def gamma_at(p, n):
    return p.gamma_values[int(np.searchsorted(p.gamma_steps, n, side="right"))]


def evaluate(p, t, x, theta, masks, gamma, nz=None):
    """The closed-loop right-hand side and what the metrics need, at one (t, x, theta).

    Returns (dx, dtheta, e, f, phi_hat, u, projection_active); e, f, phi_hat, u have m entries.
    A second-order plant's tracked signal is r = e_dot + alpha e, and f its drift's last m entries.
    nz: the step's row of the disturbance table (core/disturbance.py); the controller sees
    x + nz[MEASURE] when the measurement is noisy, and e is the true error x - x_d.
    """
    n, m = p.plant.n, p.plant.m
    nz = p.noise[0] if nz is None else nz
    sizes = tuple(int(s) for s in p.sizes)
    xd, xdd, f = np.empty(n), np.empty(n), np.empty(n)
    p.plant.xd(t, xd)
    p.plant.xd_dot(t, xdd)
    if p.uncertain:
        p.plant.f_with(x, p.prm, f)
    else:
        p.plant.f(x, f)
    y = x + nz[disturbance.MEASURE] if p.noisy else x          # what the controller sees
    if p.plant.order == 1:
        e = y - xd
        s = e
    else:
        e = y[:m] - xd[:m]
        s = (y[m:] - xd[m:]) + p.alpha * e
    if p.net_on:
        # tau = Gamma Phi'^T s = Phi'^T (gamma s) for Gamma = gamma I
        phi_hat, tau = resnet.grad_e_phi(y, theta, sizes, p.blocks, p.arch, masks, p.act_code, gamma * s, p.bias,
                                         p.slope_lag, p.transposed)
    else:                       # the feedback baseline: no network
        phi_hat, tau = np.zeros(m), np.zeros(len(theta))
    dtheta, active = project(theta, tau, p.theta_bar) if p.net_on else (tau, False)
    if p.sigma > 0.0 and p.net_on:
        dtheta = dtheta - (gamma * p.sigma) * theta       # sigma-modification: Gamma (Phi'^T e - sigma theta_hat)
    d = None
    if p.dist_kind not in (disturbance.NONE, disturbance.WHITE):
        d = np.array([disturbance.value(p.dist_kind, p.dist_amp, p.dist_start, p.dist_freq, t, nz, i) for i in range(m)])
    if p.plant.order == 1:
        u = _saturated(p, control(xdd, phi_hat, e, p.ke, p.ks))
        dx = f + u if d is None else f + u + d
    else:
        v = filtered(xdd[m:], phi_hat, e, s, p.alpha, p.ke, p.ks)
        u, acc = np.empty(m), np.empty(m)
        p.plant.mass(y, v, u)                   # the controller's M: nominal, at the state it sees
        u = _saturated(p, u)
        w = u if d is None else u + d           # the torque the arm meets
        _true_mass_inv(p, x, w, acc)
        dx = f.copy()
        dx[m:] = f[m:] + acc
    if p.noisy:
        e = x[:m] - xd[:m]                      # the metrics' error is the true one
    return dx, dtheta, e, f[n - m:], phi_hat, u, active


def _saturated(p, u):
    return u if math.isinf(p.u_max) else np.array([disturbance.saturate(ui, p.u_max) for ui in u])


def white_increment(p, x, nz):
    """The Euler-Maruyama step of white process noise, in state space: B(x_n) A sqrt(dt) xi_n."""
    n, m = p.plant.n, p.plant.m
    w = nz[disturbance.PROCESS, :m].copy()
    if p.plant.order == 1:
        return w
    acc = np.empty(m)
    _true_mass_inv(p, x, w, acc)
    return np.concatenate([np.zeros(n - m), acc])


def _true_mass_inv(p, x, w, out):
    """out = M(q)^-1 w of the true plant: its parameters under disturbance.uncertainty, else the nominal ones."""
    if p.uncertain:
        p.plant.mass_inv_with(x, p.prm, w, out)
    else:
        p.plant.mass_inv(x, w, out)


def flat_share(p, x, theta, masks):
    """(hidden neurons in force, those whose |phi'| is below sat_threshold) at (x, theta)."""
    sizes = tuple(int(s) for s in p.sizes)
    kept = flat = 0
    for j, sl in enumerate(resnet.slopes(x, theta, sizes, p.blocks, p.arch, masks, p.act_code, p.bias, p.slope_lag)):
        on = masks[j, : len(sl)] != 0.0
        kept += int(on.sum())       # exact: a count of booleans, an integer in any order
        flat += int((on & (np.abs(sl) < sat_threshold(p.act_code))).sum())      # exact: a count too
    return kept, flat


def simulate(p):
    """Integrate the closed loop of Problem `p` with the reference code. Never raises on divergence."""
    n, m = p.plant.n, p.plant.m
    step = STEP[METHODS[p.method]]
    y = np.concatenate([p.x0, p.theta0])
    sums, counts = np.zeros((3, 2, m)), np.zeros(2)
    traj = np.full((n_samples(p), len(traj_columns(n, m))), np.nan)
    max_abs_u, proj_steps, evals, status, stop = 0.0, 0, 0, OK, p.n_steps
    rescaled, overshoot = 0, 0.0
    snap = np.full((n_snaps(p), len(p.theta0)), np.nan)
    every, sat_sum, sat_steps = snap_every(p), 0.0, 0
    for k in range(p.n_steps + 1):
        t = k * p.dt
        mi = p.mask_index(k)
        masks, gamma = p.masks[mi], gamma_at(p, k)
        x, theta = y[:n], y[n:]
        nz = p.noise[k] if p.noise.shape[0] > 1 else p.noise[0]
        dx, dth, e, f, ph, u, active = evaluate(p, t, x, theta, masks, gamma, nz)
        if k % every == 0:
            snap[k // every] = theta
        if k % p.record_every == 0:
            xd = np.empty(n)
            p.plant.xd(t, xd)
            traj[k // p.record_every] = np.concatenate(
                [[t], x, xd, e, f, ph, u, [np.sqrt(dot(theta, theta))], [dropout.mask_column(mi, p.masks.shape[0] - 1)]])
        if k == p.n_steps:
            break
        if p.net_on:
            kept, flat = flat_share(p, x, theta, masks)
            if kept > 0:
                sat_sum += flat / kept
                sat_steps += 1
        phase = 0 if k < p.transient_steps else 1
        sums[0, phase] += e * e
        sums[1, phase] += (f - ph) ** 2
        sums[2, phase] += u * u
        counts[phase] += 1
        max_abs_u = max(max_abs_u, float(np.max(np.abs(u))))
        proj_steps += int(active)

        def F(tt, yy, _m=masks, _g=gamma, _nz=nz):
            d = evaluate(p, tt, yy[:n], yy[n:], _m, _g, _nz)
            return np.concatenate([d[0], d[1]])

        white = white_increment(p, x, nz) if p.dist_kind == disturbance.WHITE else None
        y = step(F, t, y, p.dt)
        if white is not None:
            y[:n] = y[:n] + white
        evals += 4 if METHODS[p.method] == "rk4" else 1
        xn = y[:n]
        if not (np.all(np.isfinite(y)) and np.max(np.abs(xn)) <= p.max_state):
            status, stop = DIVERGED, k + 1
            break
        acted, excess = to_ball(y[n:], p.theta_bar)      # theta_hat(t_{n+1}) back in the ball
        if acted:
            rescaled += 1
            overshoot = max(overshoot, excess)
    x, theta = y[:n], y[n:]
    xd = np.empty(n)
    p.plant.xd(stop * p.dt, xd)
    ef = 0.0
    for v in (x - xd)[:m]:      # summed in order, as the kernel does (np.linalg.norm's BLAS order varies by build)
        ef += v * v
    return RawResult(status, stop, sums, counts, max_abs_u, proj_steps, rescaled, overshoot, evals, x.copy(), theta.copy(),
                     float(np.sqrt(ef)), traj, 0.0, snap, sat_sum, sat_steps)
