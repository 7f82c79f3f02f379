"""Everything one run needs, as plain arrays: built from a resolved config (lbexp.config.schema.Config) and a seed.

The compiled kernel and the reference both consume a Problem, so they run the same maths on
the same data. Random streams come from numpy.random.SeedSequence(seed): stream 0 draws the
initial weights, stream 1 the dropout masks, stream 2 the off-trajectory evaluation points,
streams 3 to 5 the disturbance's draws (core/disturbance.py: process noise, measurement noise,
parameter factors), so the baseline and a dropout run with the same seed start from the same
theta_hat(0) and meet the same noise.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import activations, composite, disturbance, dropout, integrate, network, plants, resnet, sums
from .plants.base import Plant

STREAM_INIT, STREAM_MASKS, STREAM_OFFTRAJ, STREAM_PROCESS, STREAM_MEASURE, STREAM_PARAMS, STREAM_TESTSET = range(7)


@dataclass(frozen=True)
class Problem:
    plant: Plant
    sizes: np.ndarray          # L_0 .. L_{k+1}, int64: the network's, or each block's of a composed one
    act_code: int
    bias: bool
    x0: np.ndarray             # (n,)
    theta0: np.ndarray         # (P,)
    masks: np.ndarray          # (n_masks, k, width): the distinct masks; the last holds after the window
    sched: np.ndarray          # (max(until_steps, 1),) int64: the mask in force at each step of the window
    period_steps: int          # steps per mask period (0 when dropout is off)
    until_steps: int          # steps during which masks switch (0 when dropout is off)
    gamma_values: np.ndarray   # learning gain of each piece
    gamma_steps: np.ndarray    # first step of pieces 1.. (len(gamma_values) - 1)
    ke: float
    ks: float
    theta_bar: float           # inf: no projection
    theta0_norm: float         # ||theta_hat(0)||, exactly rounded (sums.norm): theta_bar's, the prepare check's, the metric's
    dt: float
    n_steps: int
    method: int                # integrate.CODE
    record_every: int          # steps between trajectory samples
    transient_steps: int
    max_state: float
    slope_lag: bool = False    # deviation.dphi_point: the authors' phi' evaluation point (network.forward)
    net_on: bool = True        # network.enabled: false is the feedback baseline (Phi_hat = 0, no update law)
    alpha: float = 0.0         # gains.alpha: r = e_dot + alpha e (second-order plants; unused otherwise)
    dist_kind: int = 0         # disturbance.kind (disturbance.KINDS), amplitude, start, frequency
    dist_amp: float = 0.0
    dist_start: float = 0.0
    dist_freq: float = 1.0
    u_max: float = math.inf    # disturbance.u_max (inf: no saturation)
    noisy: bool = False        # measurement noise on
    noise: np.ndarray = None   # (n_steps + 1, 2, n) per-step draws, or (1, 2, n) of zeros (disturbance.table)
    uncertain: bool = False    # the true plant's parameters are prm, not the plant's nominal ones
    prm: np.ndarray = None     # (len(plant.nominal),) the true parameters
    arch: int = 0              # network.arch (resnet.ARCHS): dense, or blocks composed with shortcuts
    blocks: int = 1            # network.blocks: theta stacks the blocks', masks hold blocks * k hidden layers
    transposed: bool = False   # deviation.grad_transposed (network.backward)
    sigma: float = 0.0         # projection.kind=sigma: theta_dot = Gamma (Phi'^T e - sigma theta_hat)
    law: object = None         # composite.Law for law.kind other than gradient (core/composite.py); None: the gradient law

    def mask_index(self, n):
        """Index into `masks` used during step n (from t_n to t_n + dt; dropout.mask_at)."""
        return int(dropout.mask_at(n, self.sched, self.until_steps, self.n_steps, self.masks.shape[0] - 1))


# MATLAB's default stream at start-up is the Mersenne Twister seeded 5489 (rng(0) maps to it);
# rng(s) seeds it with s. numpy's legacy RandomState seeds MT19937 the same way (init_genrand) and
# random_sample draws 53-bit doubles as MATLAB's rand does (genrand_res53), number for number.
MATLAB_DEFAULT_SEED = 5489


def authors_stream(seed):
    """The generator the authors' script draws from: MATLAB's default stream for seed 0, rng(seed) else."""
    return np.random.RandomState(MATLAB_DEFAULT_SEED if seed == 0 else seed)


def draw_theta0(rng, n, init, std, low=None, high=None, seed=0):
    """theta_hat(0): N(0, std^2); uniform on [low, high) (on [-a, a] with standard deviation std
    when no bounds are given); or `authors`, as the authors' Comparison.m line 22 draws it,
    10*rand(L_vec,1): low + (high - low) * rand from authors_stream(seed), bounds [0, 10) by default,
    in the authors' order, which is lbexp's flat theta (docs/authors-code.md)."""
    if init == "normal":
        return rng.normal(0.0, std, n)
    if init == "authors":
        lo, hi = (0.0 if low is None else float(low)), (10.0 if high is None else float(high))
        return lo + (hi - lo) * authors_stream(int(seed)).random_sample(n)
    if low is not None:
        return rng.uniform(float(low), float(high), n)
    # uniform on [-a, a] with the same standard deviation
    a = std * math.sqrt(3.0)
    return rng.uniform(-a, a, n)


def build(cfg, plant, init_weights=None, file_masks=None):
    """Problem from a resolved config (lbexp.config.schema.Config: every key present; a config
    stored before a key existed goes through schema.fill first) and a Plant.

    `init_weights` is an optional theta_hat(0) already loaded (from network.init_file), `file_masks`
    the masks of dropout.masks_file (policy file). Raises ValueError with the offending key on
    values that make no run.
    """
    # core sits below config and names none of its types: a frozen dataclass is what it takes
    # (Job, Record and run_id check for Config itself), and a dict is refused, not read
    if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
        raise TypeError(f"problem.build takes a resolved config (lbexp.config.schema.Config), not {type(cfg).__name__}")
    net, drop, gains, proj, solver = cfg.network, cfg.dropout, cfg.gains, cfg.projection, cfg.solver
    dt, horizon = float(solver.dt), float(cfg.horizon)
    n_steps = integrate.steps_for(horizon, dt, "horizon")
    law = _law(cfg)
    if law is None:
        sizes = np.array(network.layer_sizes(plant.n, plant.m, net.depth, net.width, net.bias), dtype=np.int64)
    else:                       # a bias on every layer: sizes without it (composite.offsets)
        sizes = np.array((plant.n,) + (int(net.width),) * int(net.depth) + (plant.m,), dtype=np.int64)
    blocks = int(net.blocks)
    n_theta = resnet.n_weights(tuple(sizes), blocks) if law is None else composite.n_weights(tuple(int(s) for s in sizes))
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(int(cfg.seed)).spawn(6)]

    if init_weights is None:
        theta0 = draw_theta0(streams[STREAM_INIT], n_theta, net.init, float(net.init_std),
                             net.init_low, net.init_high, int(cfg.seed))
    else:
        theta0 = np.asarray(init_weights, dtype=float)

    depth, width = int(net.depth), int(net.width)
    if drop.period is None:
        period_steps, until_steps = 0, 0
    else:
        period = float(drop.period)
        period_steps = integrate.steps_for(period, dt, "dropout.period")
        until = float(drop.until)
        window = min(until, horizon)
        until_steps = integrate.steps_for(window, dt, "dropout.until") if until < horizon else n_steps
    masks, sched, until_steps = dropout.schedule(
        drop.policy, streams[STREAM_MASKS], period_steps, until_steps, depth * blocks, width,
        int(drop.keep or 0), file_masks)

    gamma_values = np.array(gains.gamma, dtype=float)
    # a switch after the horizon never happens: its step is past the last (validation checks the
    # whole-number rule only within the run, and 1e308 s would be more steps than int64 holds)
    gamma_steps = np.array([integrate.steps_for(s, dt, "gains.gamma_switch") if s <= horizon else n_steps + 1
                            for s in gains.gamma_switch], dtype=np.int64)

    theta0_norm = sums.norm(theta0)        # exactly rounded: through theta_bar it enters the dynamics
    if proj.kind in ("none", "sigma"):
        theta_bar = math.inf
    elif proj.theta_bar is None:
        theta_bar = float(proj.margin) * theta0_norm
    else:
        theta_bar = float(proj.theta_bar)

    x0 = np.array(plant.x0 if cfg.plant.x0 is None else cfg.plant.x0, dtype=float)
    if x0.shape != (plant.n,):      # the compiled loops index the state by the plant's n: never past it
        raise ValueError(f"plant.x0: needs {plant.n} values for this plant, got {x0.size}")
    rec = cfg.record
    dist = _disturbance(cfg.disturbance, plant, n_steps, dt, streams)
    return Problem(
        plant=plant, sizes=sizes, act_code=activations.CODE[net.activation], bias=bool(net.bias),
        x0=x0, theta0=theta0, masks=masks, sched=sched, period_steps=period_steps, until_steps=until_steps,
        gamma_values=gamma_values, gamma_steps=gamma_steps, ke=float(gains.ke), ks=float(gains.ks),
        theta_bar=theta_bar, theta0_norm=theta0_norm, dt=dt, n_steps=n_steps, method=integrate.CODE[solver.method],
        record_every=integrate.steps_for(float(rec.interval), dt, "record.interval"),
        transient_steps=_transient_steps(float(cfg.metrics.transient_end), dt, n_steps),
        max_state=float(solver.max_state), slope_lag=bool(cfg.deviation.dphi_point),
        net_on=bool(net.enabled), alpha=float(gains.alpha or 0.0), **dist,
        arch=resnet.ARCHS.index(net.arch), blocks=blocks,
        transposed=bool(cfg.deviation.grad_transposed), sigma=float(proj.sigma or 0.0), law=law,
    )


def _law(cfg):
    """The composite family's composite.Law, or None for the gradient law."""
    lw = cfg.law
    if lw.kind == "gradient":
        return None
    gamma0 = float(cfg.gains.gamma[0])
    return composite.Law(kind=composite.LAWS.index(lw.kind), gamma0=gamma0,
                         kappa0=2.0 * abs(gamma0) if lw.kappa0 is None else float(lw.kappa0), beta0=float(lw.beta0),
                         k_theta=float(lw.k_theta), alpha2=float(lw.alpha2), alpha3=float(lw.alpha3), kf=float(lw.kf),
                         power=lw.gamma_norm == "power",
                         gamma_first=bool(cfg.deviation.gamma_first), fhat_lag=bool(cfg.deviation.fhat_lag))


def testset_points(cfg, n):
    """The test set (testset.*): testset.points points uniform in [-half_width, half_width)^n, from the seed's own stream."""
    rng = np.random.default_rng(np.random.SeedSequence(int(cfg.seed)).spawn(STREAM_TESTSET + 1)[STREAM_TESTSET])
    h = float(cfg.testset.half_width)
    return rng.uniform(-h, h, (int(cfg.testset.points), n))


def _transient_steps(transient_end, dt, n_steps):
    """Steps before metrics.transient_end: 0 for 0 (the whole run is steady), at most the run's."""
    if transient_end == 0.0:
        return 0
    if transient_end >= n_steps * dt:       # at or past the horizon: the whole run is transient
        return n_steps
    return min(n_steps, integrate.steps_for(transient_end, dt, "metrics.transient_end"))


def _disturbance(d, plant, n_steps, dt, streams):
    """The Problem's disturbance fields from the disturbance.* keys."""
    xd_rms = _xd_rms(plant, n_steps, dt) if d.noise_snr_db is not None else np.zeros(plant.n)
    std = disturbance.noise_std(d, xd_rms)
    noise = disturbance.table(d, plant.n, plant.m, n_steps + 1, dt, std, streams[STREAM_PROCESS],
                              streams[STREAM_MEASURE])
    factors = disturbance.factors(float(d.uncertainty), len(plant.nominal), streams[STREAM_PARAMS])
    return dict(dist_kind=disturbance.KINDS.index(d.kind), dist_amp=float(d.amplitude),
                dist_start=float(d.start), dist_freq=float(d.frequency),
                u_max=math.inf if d.u_max is None else float(d.u_max), noisy=bool(np.any(std > 0)), noise=noise,
                uncertain=float(d.uncertainty) > 0, prm=np.array(plant.nominal, dtype=float) * factors)


def _xd_rms(plant, n_steps, dt):
    """RMS of each x_d component over the run's step grid (the signal of disturbance.noise_snr_db)."""
    ts = np.arange(n_steps + 1) * dt
    X = np.empty((len(ts), plant.n))
    plant_code = plants.code(plant)
    if plant_code >= 0:
        _around_xd(plant_code, ts, np.zeros(len(ts)), np.zeros((len(ts), plant.n)), X)
    else:
        for i, t in enumerate(ts):
            plant.xd(t, X[i])
    return np.sqrt(sums.rows_fsum((X * X).T) / len(ts))        # each component's mean square, exactly rounded


def offtraj_points(cfg, plant, n_points, radius):
    """Off-trajectory evaluation points: x_d(t) + radius * (uniform direction, uniform radius^(1/n)).

    t uniform on [0, horizon]; the points fill balls of `radius` around the desired trajectory.
    """
    rng = np.random.default_rng(np.random.SeedSequence(int(cfg.seed)).spawn(3)[STREAM_OFFTRAJ])
    n = plant.n
    ts = rng.uniform(0.0, float(cfg.horizon), n_points)
    d = rng.normal(size=(n_points, n))
    d /= sums.rows_norm(d)[:, None]
    # u^(1/n) by libm's pow, one scalar at a time: numpy's power on an array dispatches to SIMD
    # kernels (SVML's with AVX-512) whose last bit differs from the scalar one (tests/test_portable.py)
    r = radius * np.array([math.pow(u, 1.0 / n) for u in rng.uniform(size=n_points)], dtype=float)
    out = np.empty((n_points, n))
    plant_code = plants.code(plant)
    if plant_code >= 0:
        _around_xd(plant_code, ts, r, d, out)
    else:                       # a user plant: the same arithmetic, one call per point from Python
        xd = np.empty(n)
        for i, t in enumerate(ts):
            plant.xd(t, xd)
            out[i] = xd + r[i] * d[i]
    return out


@njit(cache=True, error_model="numpy")
def _around_xd(plant_code, ts, r, d, out):
    """out[i] = x_d(ts[i]) + r[i] d[i] for a built-in plant, compiled (point by point from Python it cost milliseconds a run)."""
    xd = np.empty(out.shape[1])
    for i in range(ts.shape[0]):
        plants.xd(plant_code, ts[i], xd)
        for j in range(out.shape[1]):
            out[i, j] = xd[j] + r[i] * d[i, j]
