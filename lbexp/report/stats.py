"""Statistics over seeds, by scipy.stats: intervals, paired improvements, signed-rank tests."""

import math

import numpy as np
from scipy import stats

BOOT_SEED = 0          # bootstrap resampling stream: fixed so a report is byte-identical when regenerated
BOOT_RESAMPLES = 9999


def mean_ci(x, level=0.95):
    """(mean, lo, hi): Student-t interval for the mean; NaNs where fewer than 2 values."""
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    m = float(np.mean(x))
    if len(x) < 2:
        return m, math.nan, math.nan
    if np.all(x == x[0]):       # no spread (the feedback baseline: every seed the same run): the interval is the point
        return m, m, m
    lo, hi = stats.t.interval(level, len(x) - 1, loc=m, scale=stats.sem(x))
    return m, float(lo), float(hi)


def median_ci(x, level=0.95):
    """(median, lo, hi): bootstrap percentile interval of the median; NaNs where fewer than 2 values,
    and where any value is NaN (the median is undefined then; scipy would warn and say the same)."""
    x = np.asarray(x, dtype=float)
    if len(x) == 0 or np.isnan(x).any():
        return math.nan, math.nan, math.nan
    if len(x) < 2:
        return float(x[0]), math.nan, math.nan
    res = stats.bootstrap((x,), np.median, confidence_level=level, n_resamples=BOOT_RESAMPLES,
                          method="percentile", random_state=np.random.default_rng(BOOT_SEED))
    return float(np.median(x)), float(res.confidence_interval.low), float(res.confidence_interval.high)


def paired_improvement(base, other, level=0.95):
    """Percent improvement 100 (base - other) / base per seed, paired.

    Returns dict: n, median, lo, hi (bootstrap percentile interval of the median), p (Wilcoxon
    signed-rank, two-sided, on base - other), share (fraction of seeds that improve).
    """
    base, other = np.asarray(base, float), np.asarray(other, float)
    with np.errstate(divide="ignore", invalid="ignore"):    # a zero base: the improvement is undefined (inf, NaN)
        pct = 100.0 * (base - other) / base
    out = {"n": len(pct), "median": float(np.median(pct)) if len(pct) else math.nan,
           "share": float(np.mean(pct > 0)) if len(pct) else math.nan, "lo": math.nan, "hi": math.nan, "p": math.nan}
    if len(pct) >= 2:
        _, out["lo"], out["hi"] = median_ci(pct, level)
        d = base - other
        if np.any(d != 0):
            out["p"] = float(stats.wilcoxon(base, other).pvalue)
    return out


def holm(ps):
    """Holm's step-down adjustment of p values for testing them together (family-wise error):
    sorted ascending, p_(i) -> max over j <= i of min(1, (m - j + 1) p_(j)); NaNs (no test) are
    left out of m and stay NaN. Returns the adjusted values in the input order."""
    ps = np.asarray(ps, float)
    out = np.full(len(ps), math.nan)
    idx = [i for i in np.argsort(ps, kind="stable") if not math.isnan(ps[i])]
    m, running = len(idx), 0.0
    for rank, i in enumerate(idx):
        running = max(running, min(1.0, (m - rank) * ps[i]))
        out[i] = running
    return out


def paired_table(pairs, metrics, level=0.95):
    """Paired improvements for several comparisons and metrics, with Holm's adjustment across
    the whole table: `pairs` is [(label dict, base frame, other frame)] with frames indexed by the
    pairing key; returns a list of dicts (label fields, metric, n, median, lo, hi, p, p_holm, share).
    Pairs are matched by index, never by position, in index order; where the two sides' keys differ,
    the pairs are those both have (n says how many): `report paper` relies on it, `lbexp compare`
    refuses unequal sides before it gets here."""
    rows = []
    for label, base, other in pairs:
        keys = sorted(set(base.index) & set(other.index))
        for m in metrics:
            imp = paired_improvement(base.loc[keys, m].to_numpy(), other.loc[keys, m].to_numpy(), level)
            rows.append({**label, "metric": m, **imp})
    for r, adj in zip(rows, holm([r["p"] for r in rows])):
        r["p_holm"] = float(adj)
    return rows


def beats(row, alpha):
    """How a paired row (paired_table's: n, median, p_holm) reads against its baseline: "beats" or
    "is worse than" where Holm's p is below alpha, else "does not significantly beat"."""
    sig = row["n"] >= 2 and not math.isnan(row["p_holm"]) and row["p_holm"] < alpha
    return ("beats" if row["median"] > 0 else "is worse than") if sig else "does not significantly beat"
