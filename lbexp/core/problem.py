"""Everything one run needs, as plain arrays: built from a resolved config dict and a seed.

The compiled kernel and the reference both consume a Problem, so they run the same maths on
the same data. Random streams come from numpy.random.SeedSequence(seed): stream 0 draws the
initial weights, stream 1 the dropout masks, stream 2 the off-trajectory evaluation points, so
the baseline and a dropout run with the same seed start from the same theta_hat(0).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import activations, dropout, integrate, network, plants
from .plants.base import Plant

STREAM_INIT, STREAM_MASKS, STREAM_OFFTRAJ = 0, 1, 2


@dataclass
class Problem:
    plant: Plant
    sizes: np.ndarray          # L_0 .. L_{k+1}, int64
    act_code: int
    bias: bool
    x0: np.ndarray             # (n,)
    theta0: np.ndarray         # (P,)
    masks: np.ndarray          # (n_periods + 1, k, width): the last entry is all ones (R = I)
    period_steps: int          # steps per mask period (0 when dropout is off)
    until_steps: int          # steps during which masks switch (0 when dropout is off)
    gamma_values: np.ndarray   # learning gain of each piece
    gamma_steps: np.ndarray    # first step of pieces 1.. (len(gamma_values) - 1)
    ke: float
    ks: float
    theta_bar: float           # inf: no projection
    dt: float
    n_steps: int
    method: int                # integrate.CODE
    record_every: int          # steps between trajectory samples
    transient_steps: int
    max_state: float

    def mask_index(self, n):
        """Index into `masks` used during step n (from t_n to t_n + dt)."""
        if n < self.until_steps:
            return n // self.period_steps
        return self.masks.shape[0] - 1


def draw_theta0(rng, n, init, std):
    if init == "normal":
        return rng.normal(0.0, std, n)
    # uniform on [-a, a] with the same standard deviation
    a = std * math.sqrt(3.0)
    return rng.uniform(-a, a, n)


def build(cfg, plant, init_weights=None):
    """Problem from a resolved config dict (see lbexp.config.schema) and a Plant.

    `init_weights` is an optional theta_hat(0) already loaded (from network.init_file).
    Raises ValueError with the offending key on values that make no run.
    """
    net, drop, gains, proj, solver = cfg["network"], cfg["dropout"], cfg["gains"], cfg["projection"], cfg["solver"]
    dt, horizon = float(solver["dt"]), float(cfg["horizon"])
    n_steps = integrate.steps_for(horizon, dt, "horizon")
    sizes = np.array(network.layer_sizes(plant.n, plant.n, net["depth"], net["width"], net["bias"]), dtype=np.int64)
    n_theta = network.n_weights(tuple(sizes))
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(int(cfg["seed"])).spawn(3)]

    if init_weights is None:
        theta0 = draw_theta0(streams[STREAM_INIT], n_theta, net["init"], float(net["init_std"]))
    else:
        theta0 = np.asarray(init_weights, dtype=float)

    depth, width = int(net["depth"]), int(net["width"])
    if drop["period"] is None:
        period_steps, until_steps, n_periods = 0, 0, 0
    else:
        period = float(drop["period"])
        period_steps = integrate.steps_for(period, dt, "dropout.period")
        until = float(drop["until"])
        window = min(until, horizon)
        until_steps = integrate.steps_for(window, dt, "dropout.until") if until < horizon else n_steps
        n_periods = -(-until_steps // period_steps)
    masks = np.ones((n_periods + 1, depth, width))
    if n_periods:
        masks[:n_periods] = dropout.draw_masks(streams[STREAM_MASKS], n_periods, depth, width, int(drop["keep"]))

    gamma_values = np.array(gains["gamma"], dtype=float)
    gamma_steps = np.array([integrate.steps_for(s, dt, "gains.gamma_switch") for s in gains["gamma_switch"]], dtype=np.int64)

    if proj["kind"] == "none":
        theta_bar = math.inf
    elif proj["theta_bar"] is None:
        theta_bar = float(proj["margin"]) * float(np.linalg.norm(theta0))
    else:
        theta_bar = float(proj["theta_bar"])

    x0 = np.array(plant.x0 if cfg["plant"]["x0"] is None else cfg["plant"]["x0"], dtype=float)
    rec = cfg["record"]
    return Problem(
        plant=plant, sizes=sizes, act_code=activations.CODE[net["activation"]], bias=bool(net["bias"]),
        x0=x0, theta0=theta0, masks=masks, period_steps=period_steps, until_steps=until_steps,
        gamma_values=gamma_values, gamma_steps=gamma_steps, ke=float(gains["ke"]), ks=float(gains["ks"]),
        theta_bar=theta_bar, dt=dt, n_steps=n_steps, method=integrate.CODE[solver["method"]],
        record_every=integrate.steps_for(float(rec["interval"]), dt, "record.interval"),
        transient_steps=min(n_steps, integrate.steps_for(float(cfg["metrics"]["transient_end"]), dt, "metrics.transient_end")),
        max_state=float(solver["max_state"]),
    )


def offtraj_points(cfg, plant, n_points, radius):
    """Off-trajectory evaluation points: x_d(t) + radius * (uniform direction, uniform radius^(1/n)).

    t uniform on [0, horizon]; the points fill balls of `radius` around the desired trajectory.
    """
    rng = np.random.default_rng(np.random.SeedSequence(int(cfg["seed"])).spawn(3)[STREAM_OFFTRAJ])
    n = plant.n
    ts = rng.uniform(0.0, float(cfg["horizon"]), n_points)
    d = rng.normal(size=(n_points, n))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = radius * rng.uniform(size=n_points) ** (1.0 / n)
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
