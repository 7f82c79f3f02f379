"""Metrics from a RawResult, in the paper's conventions (docs/paper.md, docs/metrics.md).

- e_rms, ferr_rms, u_rms: sqrt(sum_i mean_t q_i(t)^2), the 2-norm over components of each
  component's time-RMS (time-normalised), over the steps t_n of the run.
- u_paper: the paper's control-effort column, sqrt(sum_t (1/n) sum_i u_i(t)^2) over the
  samples of the authors' 0.01 s grid (metrics.paper_dt), i.e. u_rms * sqrt(N_paper / n) with
  N_paper = duration / paper_dt. It grows with sqrt(N_paper), not with the solver step.
- *_transient / *_steady: the same over t < metrics.transient_end and over the rest.
- proj_active_share: share of steps at whose start the continuous projection acted; proj_rescaled_share:
  share of steps after which the discrete projection scaled theta_hat back onto the ball;
  proj_overshoot: the largest ||theta_hat|| / theta_bar - 1 it removed (0 if it never acted).
"""

import math

from . import sums
from .closed_loop import OK, STATUS

NAMES = ("e", "ferr", "u")


def _norm_rms(s, count):
    """sqrt(sum_i s_i / count), the components summed in order (sums.sequential)."""
    return math.sqrt(sums.sequential(s) / count) if count > 0 else math.nan


def summarize(raw, n, dt, paper_dt):
    """The metrics of `raw`; n: the components of u (the plant's m)."""
    out = {"status": STATUS[raw.status]}
    counts = raw.counts
    steps = float(counts[0] + counts[1])     # step counts: integers, so their sum is exact
    for q, name in enumerate(NAMES):
        out[f"{name}_rms"] = _norm_rms(raw.sums[q, 0] + raw.sums[q, 1], steps)     # per component: transient + steady
        out[f"{name}_rms_transient"] = _norm_rms(raw.sums[q, 0], counts[0])
        out[f"{name}_rms_steady"] = _norm_rms(raw.sums[q, 1], counts[1])
    for suffix, c in (("", steps), ("_transient", counts[0]), ("_steady", counts[1])):
        n_paper = c * dt / paper_dt
        out[f"u_paper{suffix}"] = out[f"u_rms{suffix}"] * math.sqrt(n_paper / n) if c > 0 else math.nan
    out["u_max"] = raw.max_abs_u
    out["e_final"] = raw.e_final
    out["proj_active_share"] = raw.proj_steps / max(1.0, steps)
    out["proj_rescaled_share"] = raw.rescaled_steps / max(1.0, steps)
    out["proj_overshoot"] = raw.overshoot
    out["diverged_at"] = raw.stop_step * dt if raw.status != OK else math.nan
    out["rhs_evals"] = raw.rhs_evals
    out["wall_s"] = raw.wall_s
    return out
