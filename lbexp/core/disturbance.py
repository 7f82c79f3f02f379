"""What the plant meets besides the controller (the disturbance.* keys), as plain arrays and one
compiled function that both backends call, so that they agree to the bit.

- An additive disturbance d(t) enters where the input does: x_dot = f(x) + u + d for a
  first-order plant, M q_ddot + ... = tau + d (a torque) for a second-order one.
  constant: d = A; step: d = A for t >= start; sine: d = A sin(2 pi frequency t), every
  component alike; band: band-limited noise, an Ornstein-Uhlenbeck process of stationary
  standard deviation A and cutoff `frequency` (its exact discretisation, held over each step);
  white: white noise of intensity A, stepped as Euler-Maruyama: after each step the state moves
  by B(x_n) A sqrt(dt) xi_n, xi_n ~ N(0, I), B the input matrix (I, or (0, M(q)^-1)).
- Measurement noise: the controller sees y = x + v_n (v_n ~ N(0, diag(std^2)), held over step
  n), by noise_std or by noise_snr_db (std_i = RMS over the run of x_d,i / 10^(SNR / 20));
  the metrics keep the true error x - x_d.
- Actuator saturation: each u_i clipped to [-u_max, u_max] before it enters the plant.
- Parameter uncertainty (second-order plants): the true plant's parameters scaled by factors
  drawn per seed uniformly in [1 - p, 1 + p]; the controller's M(q) keeps the nominal ones.

Every draw comes from the run's seed through a SeedSequence child of its own (problem.STREAM_*),
one fresh N(0, 1) per step and component, drawn before the run: the same seed gives the same
bits whatever the worker count, the batching or the backend.
"""

import math

import numpy as np
from numba import njit

KINDS = ("none", "constant", "step", "sine", "white", "band")
NONE, CONSTANT, STEP, SINE, WHITE, BAND = range(len(KINDS))
# rows of the per-step table (n_steps, 2, n): the process row (band: d_n; white: the increment
# A sqrt(dt) xi_n, in input space) and the measurement row (v_n)
PROCESS, MEASURE = 0, 1


@njit(cache=True)
def value(kind, amp, start, freq, t, nz, i):
    """d_i at time t during the step whose table row is nz (the deterministic kinds and band)."""
    if kind == CONSTANT:
        return amp
    if kind == STEP:
        return amp if t >= start else 0.0
    if kind == SINE:
        return amp * math.sin(2.0 * math.pi * freq * t)
    if kind == BAND:
        return nz[PROCESS, i]
    return 0.0


@njit(cache=True, inline="always")
def saturate(u, u_max):
    return -u_max if u < -u_max else (u_max if u > u_max else u)


def noise_std(d, xd_rms):
    """The measurement noise's standard deviation per state component (zeros: none)."""
    if d.noise_std is not None:
        return np.full(xd_rms.shape, float(d.noise_std))
    if d.noise_snr_db is not None:
        return xd_rms / 10.0 ** (float(d.noise_snr_db) / 20.0)
    return np.zeros(xd_rms.shape)


def table(d, n, m, n_steps, dt, std, process_rng, measure_rng):
    """The per-step draws, (n_steps, 2, n); (1, 2, n) of zeros when nothing is random."""
    kind = KINDS.index(d.kind)
    random_process = kind in (WHITE, BAND)
    if not random_process and not np.any(std > 0):
        return np.zeros((1, 2, n))
    out = np.zeros((n_steps, 2, n))
    if random_process:
        xi = process_rng.standard_normal((n_steps, m))
        amp = float(d.amplitude)
        if kind == WHITE:
            out[:, PROCESS, :m] = amp * math.sqrt(dt) * xi
        else:
            a = math.exp(-2.0 * math.pi * float(d.frequency) * dt)
            b = amp * math.sqrt(1.0 - a * a)
            z = amp * process_rng.standard_normal(m)          # the stationary start
            for k in range(n_steps):
                out[k, PROCESS, :m] = z
                z = a * z + b * xi[k]
    if np.any(std > 0):
        out[:, MEASURE, :] = std * measure_rng.standard_normal((n_steps, n))
    return out


def factors(p, n_params, rng):
    """Per-seed factors on the plant's parameters, uniform in [1 - p, 1 + p]."""
    return 1.0 + p * rng.uniform(-1.0, 1.0, n_params) if p > 0 else np.ones(n_params)
