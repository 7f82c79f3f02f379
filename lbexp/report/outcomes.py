"""How a run's outcome enters a statistic: every seed counts (docs/metrics.md, "Outcomes").

A finished run (status ok) scores its metric. A diverged run (a state left solver.max_state, or
went non-finite) scores +inf on every metric: worse than every finished run, tied with every other
diverged run. All of lbexp's compared metrics are lower-is-better. A failure record (lbexp or a
user plant raised) is not an outcome of the controller: it has no summary row, so its seed is no pair.

Per seed, the log ratio of `base` to `other`, the scale of every paired statistic (signed_rank.py),
and the improvement of `other` over `base` in percent of base, a single realisation's figure:
                       log ratio           improvement
  both finished        log b - log o       100 (b - o) / b
  only base diverged   +inf                +100  (the other arm removed the whole of a failure)
  only other diverged  -inf                -inf
  both diverged        0 (a tie)           0

scipy's bootstrap interpolates between order statistics, and inf - inf is NaN: statistics that
meet infinities compute on `lift`ed values (+-inf -> +-WORST, a finite number far beyond any
metric) and `drop` maps a result back (|v| >= WORST / 1e6 -> +-inf). Every order-based statistic
(median, quantiles, ranks, signed-rank p) is unchanged by the lift, and a mean that meets a
WORST is beyond the threshold, so it reads inf, as it should.
"""

import numpy as np

from ..status import OUTCOMES, Status

FINISHED, DIVERGED = Status.OK, Status.DIVERGED
WORST = 1e300
BEYOND = WORST / 1e6         # a mean of up to a million values, one of them WORST, still reads inf


def runs(df):
    """The rows of a summary frame that are outcomes (finished or diverged)."""
    return df[df["status"].isin(OUTCOMES)]


def scores(frame, metric):
    """The metric of each run of `frame` (rows with `status`), +inf where the run diverged."""
    status = frame["status"].to_numpy()
    unknown = set(status) - {FINISHED, DIVERGED}
    if unknown:
        raise ValueError(f"statuses {sorted(unknown)} are no outcome (expected {FINISHED!r} or {DIVERGED!r})")
    x = frame[metric].to_numpy(dtype=float).copy()
    x[status == DIVERGED] = np.inf
    return x


def diverged(x):
    return np.isposinf(np.asarray(x, float))


def improvement(b, o):
    """Per-seed percent improvement of o over b under the outcome rules (module docstring)."""
    b, o = np.asarray(b, float), np.asarray(o, float)
    db, do = diverged(b), diverged(o)
    fin = ~db & ~do
    out = np.zeros(len(b))
    with np.errstate(divide="ignore", invalid="ignore"):       # a zero base: undefined (inf, NaN), as before
        out[fin] = 100.0 * (b[fin] - o[fin]) / b[fin]
    out[db & ~do] = 100.0
    out[do & ~db] = -np.inf
    return out


def log_ratio(b, o):
    """Per seed log b - log o under the outcome rules (module docstring): exactly antisymmetric (swapping
    the arms negates it to the bit); 0 where b == o (a metric of 0 in both too); NaN where a metric is
    negative or NaN (no ratio)."""
    b, o = np.asarray(b, float), np.asarray(o, float)
    db, do = diverged(b), diverged(o)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.log(b) - np.log(o)
    r[b == o] = 0.0
    r[db & ~do] = np.inf
    r[do & ~db] = -np.inf
    return r


def lift(x):
    """+-inf -> +-WORST, so that scipy's arithmetic on order statistics stays finite."""
    x = np.asarray(x, float)
    return np.where(np.isinf(x), np.sign(x) * WORST, x)


def drop(v):
    """A statistic of lifted values back on the outcome scale: beyond WORST / 1e6 is +-inf."""
    v = float(v)
    return np.inf if v >= BEYOND else (-np.inf if v <= -BEYOND else v)


def median(x):
    """The median of outcomes (infinities included: order statistics like any other)."""
    return drop(np.median(lift(x)))


def paired(base, other, metric):
    """(r, fixed): over the seeds both frames (indexed by the pairing key) hold, in key order, the
    per-seed log ratio of base to other and which pairs hold a divergence."""
    keys = sorted(set(base.index) & set(other.index))
    b, o = scores(base.loc[keys], metric), scores(other.loc[keys], metric)
    return log_ratio(b, o), diverged(b) | diverged(o)
