"""Statistics over seeds, by scipy.stats: intervals, the paired procedure (signed_rank.py) and McNemar's
test, Holm within declared families, the probability of improvement, the IQM; every seed counted
(outcomes.py)."""

import math
import warnings

import numpy as np
from scipy import stats

from .levels import ALPHA
from .outcomes import diverged, drop, lift, log_ratio, median, scores
from .signed_rank import shift_percent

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


def _boot(stat, data, level, paired=False):
    """(lo, hi): scipy's percentile bootstrap of `stat` (vectorised along `axis`) over lifted values
    (outcomes.lift), back on the outcome scale; the fixed BOOT_SEED stream makes a report
    byte-identical when regenerated."""
    data = tuple(lift(d) for d in data)
    # scipy squares the resampled statistics for a standard error the percentile interval does not use
    # (a WORST overflows), and warns of a degenerate distribution where most seeds tie (a percentile
    # interval is still the right one there)
    with np.errstate(over="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        res = stats.bootstrap(data, stat, confidence_level=level, n_resamples=BOOT_RESAMPLES, method="percentile",
                              paired=paired, random_state=np.random.default_rng(BOOT_SEED))
    return drop(res.confidence_interval.low), drop(res.confidence_interval.high)


def median_ci(x, level=0.95):
    """(median, lo, hi): bootstrap percentile interval of the median; NaNs where fewer than 2 values,
    and where any value is NaN (the median is undefined then; scipy would warn and say the same).
    Infinite values (diverged runs, outcomes.py) are order statistics like any other."""
    x = np.asarray(x, dtype=float)
    if len(x) == 0 or np.isnan(x).any():
        return math.nan, math.nan, math.nan
    med = median(x)
    if len(x) < 2:
        return med, math.nan, math.nan
    lo, hi = _boot(np.median, (x,), level)
    return med, lo, hi


def wilson(k, n, level=0.95):
    """(rate, lo, hi): k of n, with Wilson's score interval (scipy's binomtest); NaNs where n is 0."""
    if n == 0:
        return math.nan, math.nan, math.nan
    ci = stats.binomtest(int(k), int(n)).proportion_ci(level, method="wilson")
    return k / n, float(ci.low), float(ci.high)


def mcnemar(base_div, other_div):
    """Exact McNemar p on paired (diverged, finished) outcomes: the two-sided binomial test of the
    discordant pairs (only base diverged against only other diverged) at 1/2; NaN (no test) where
    no pair is discordant."""
    base_div, other_div = np.asarray(base_div, bool), np.asarray(other_div, bool)
    b, c = int(np.sum(base_div & ~other_div)), int(np.sum(other_div & ~base_div))
    return float(stats.binomtest(b, b + c, 0.5).pvalue) if b + c else math.nan


def prob_improvement(b, o, level=0.95):
    """(P, lo, hi): the probability that `o` beats `b` on the same seed, P(o < b) + P(o = b) / 2 over
    the pairs (two diverged runs tie), and a paired bootstrap interval."""
    b, o = np.asarray(b, float), np.asarray(o, float)
    win = np.where(o < b, 1.0, np.where(o == b, 0.5, 0.0))
    if len(win) == 0 or np.isnan(b).any() or np.isnan(o).any():
        return math.nan, math.nan, math.nan
    if len(win) < 2 or np.all(win == win[0]):
        return float(win.mean()), float(win.mean()), float(win.mean())
    return (float(win.mean()), *_boot(lambda w, axis: np.mean(w, axis=axis), (win,), level))


def iqm(x):
    """The interquartile mean: the mean of the middle half (scipy's trim_mean at 25 %); inf where
    more than a quarter of the runs diverged."""
    return drop(stats.trim_mean(lift(x), 0.25)) if len(x) else math.nan


def iqm_ci(x, level=0.95):
    x = np.asarray(x, float)
    if len(x) < 2:
        return iqm(x), math.nan, math.nan
    if np.all(x == x[0]):
        return iqm(x), iqm(x), iqm(x)
    return (iqm(x), *_boot(lambda a, axis: stats.trim_mean(a, 0.25, axis=axis), (x,), level))


TAIL_Q = 0.9        # the tail figure: the 90th percentile over seeds (inf where at least 10 % diverged)


def tail(x, q=TAIL_Q):
    return drop(np.quantile(lift(x), q)) if len(x) else math.nan


def arm(x, level=0.95):
    """Every seed of one arm (outcomes.scores): n, diverged with its Wilson interval, the IQM with a
    bootstrap interval, the median and the tail figure."""
    x = np.asarray(x, float)
    k = int(np.sum(diverged(x)))
    rate, rlo, rhi = wilson(k, len(x), level)
    m, lo, hi = iqm_ci(x, level)
    return {"n": len(x), "diverged": k, "fail_rate": rate, "fail_lo": rlo, "fail_hi": rhi, "iqm": m, "iqm_lo": lo,
            "iqm_hi": hi, "median": median(x) if len(x) else math.nan, "p90": tail(x)}


def paired_improvement(base, other, alpha=ALPHA):
    """The paired comparison of `other` against `base` (outcomes.scores of the same seeds, in order), by
    the one paired procedure (signed_rank.py: the Hodges-Lehmann shift of the per-seed log ratios, the
    signed-rank test, the interval that inverts it).

    Over every pair: n, failures (pairs where an arm diverged), effect (the shift as a percent
    improvement) with its interval lo, hi and the test's p, share (pairs that improve), the
    probability of improvement poi with poi_lo, poi_hi, each arm's divergences and the exact McNemar
    p on them. Over the pairs where both finished (labelled survivors): surv_n, surv_effect,
    surv_lo, surv_hi, surv_p.
    """
    base, other = np.asarray(base, float), np.asarray(other, float)
    r = log_ratio(base, other)
    db, do = diverged(base), diverged(other)
    out = {"n": len(r), "failures": int(np.sum(db | do)), "base_diverged": int(db.sum()),
           "other_diverged": int(do.sum()), "share": float(np.mean(r > 0)) if len(r) else math.nan,
           "mcnemar_p": mcnemar(db, do)}
    out["effect"], out["lo"], out["hi"], out["p"] = shift_percent(r, alpha)
    out["poi"], out["poi_lo"], out["poi_hi"] = prob_improvement(base, other, 1 - alpha)
    fin = ~db & ~do
    out["surv_n"] = int(fin.sum())
    if fin.all():           # no failure: the survivors are every pair
        out.update(surv_effect=out["effect"], surv_lo=out["lo"], surv_hi=out["hi"], surv_p=out["p"])
        return out
    out["surv_effect"], out["surv_lo"], out["surv_hi"], out["surv_p"] = shift_percent(r[fin], alpha)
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


def holm_by(ps, families):
    """Holm within each family: ps[i] is adjusted among the ps whose families[i] is the same, and no
    other (a test added to one family moves no adjusted p of another)."""
    ps, out = np.asarray(ps, float), np.full(len(ps), math.nan)
    fam = np.asarray(families, dtype=object)
    for f in dict.fromkeys(families):
        at = np.flatnonzero(fam == f)
        out[at] = holm(ps[at])
    return out


def label_family(label, metric):
    """The default family: the comparison label's "family", else one family of every test of the table."""
    return label.get("family", "all")


def family_sizes(rows):
    """family -> the tests Holm's correction counts in it, from paired_table's rows (their family_size)."""
    return {r["family"]: r["family_size"] for r in rows}


def family_lines(families, sizes):
    """A report header's lines naming its declared families (name -> what it holds) and the tests
    Holm's correction counts in each (`family_sizes`)."""
    return [f"- family `{f}` ({sizes.get(f, 0)} tests): {what}" for f, what in families.items()]


def paired_table(pairs, metrics, alpha=ALPHA, family=label_family):
    """Paired improvements for several comparisons and metrics, with Holm's adjustment within declared
    families: `pairs` is [(label dict, base frame, other frame)], frames of finished and diverged runs
    (status and the metrics) indexed by the pairing key; `family(label, metric)` names the family of a
    comparison's signed-rank test of a metric, and `family(label, None)` the family of its McNemar
    test. The families are the caller's, fixed in its code before any data is read. Returns a list of
    dicts (label fields, metric and paired_improvement's fields, family, p_holm, mcnemar_family,
    mcnemar_holm, surv_p_holm, and family_size, the tests Holm counts in the row's family).

    Pairs are matched by index, never by position, in index order; where the two sides' keys
    differ, the pairs are those both have (n says how many): `report paper` relies on it, `lbexp
    compare` refuses unequal sides before it gets here. The survivors-only p values are a family of
    their own beside each family, not instead."""
    rows, mcn = [], []
    for label, base, other in pairs:
        for side in (base, other):
            check_unique(side, label)
        keys = sorted(set(base.index) & set(other.index))
        b, o = base.loc[keys], other.loc[keys]
        first = len(rows)
        mf = family(label, None)
        for m in metrics:
            rows.append({**label, "metric": m, **paired_improvement(scores(b, m), scores(o, m), alpha),
                         "family": family(label, m), "mcnemar_family": mf})
        mcn.append((first, rows[first]["mcnemar_p"] if len(rows) > first else math.nan, mf))
    # every test once: each row's signed-rank p, each comparison's McNemar p
    ps, fams = [r["p"] for r in rows] + [p for _, p, _ in mcn], [r["family"] for r in rows] + [f for _, _, f in mcn]
    adj = holm_by(ps, fams)
    for r, a in zip(rows, adj):
        r["p_holm"] = float(a)
    for (first, _, _), a in zip(mcn, adj[len(rows):]):
        for r in rows[first:first + len(metrics)]:
            r["mcnemar_holm"] = float(a)
    for r, a in zip(rows, holm_by([r["surv_p"] for r in rows], [r["family"] for r in rows])):
        r["surv_p_holm"] = float(a)
    for r in rows:                     # the tests Holm counts in the row's family (a NaN is no test)
        r["family_size"] = sum(f == r["family"] and not math.isnan(p) for p, f in zip(ps, fams))
    return rows


def check_unique(frame, label):
    """UserError where a side of a comparison holds two runs for one pairing key: a study that was run
    again after its config changed holds both (the old runs keep their membership), and pairing them
    by position would compare the wrong runs."""
    dup = frame.index[frame.index.duplicated()]
    if len(dup):
        from ..errors import UserError
        what = ", ".join(f"{k}={v}" for k, v in label.items())
        ids = ", ".join(str(r) for r in frame.loc[[dup[0]], "run_id"]) if "run_id" in frame else ""
        raise UserError(f"{what}: {len(dup)} pairing keys hold more than one run (first: {dup[0]!r}, runs {ids}); "
                        "a study run again after its config changed keeps the old runs: run it under a new study "
                        "name (study=...), or in a new store", "--study")


def pairs_note(row):
    """What a report's prose says of a row's pairs: "n pairs, k with a failure"."""
    return f"{row['n']} pairs, {row['failures']} with a failure"


def significant(row, alpha):
    """Whether a paired row (paired_table's) is significant after Holm's correction within its family."""
    return row["n"] >= 2 and not math.isnan(row["p_holm"]) and row["p_holm"] < alpha


def beats(row, alpha):
    """How a paired row (paired_table's: n, effect, p_holm) reads against its baseline: "beats" or
    "is worse than" where Holm's p is below alpha, else "does not significantly beat"."""
    return ("beats" if row["effect"] > 0 else "is worse than") if significant(row, alpha) else \
        "does not significantly beat"
