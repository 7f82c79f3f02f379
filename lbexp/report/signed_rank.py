"""The paired procedure of every report, `compare` and `power`: one estimate, its interval and its test,
on one scale, so that the interval excludes 0 exactly when p < alpha (docs/metrics.md, "Paired
comparisons").

Scale. Per seed the log ratio r = log b - log o of the base's metric b to the other's o
(outcomes.log_ratio; lower is better, so r > 0 is an improvement; swapping the arms negates r to the
bit). It is scale-free and symmetric: halving and doubling are the same size. Outcomes keep their
rules: r = +inf where only the base diverged, -inf where only the other did, 0 where both did (a
tie). Statistics meet the infinities lifted (outcomes.lift), as order statistics.

Estimate. The Hodges-Lehmann shift: the median of the M = n (n + 1) / 2 Walsh averages
(r_i + r_j) / 2, i <= j. Reported as the percent improvement at that ratio, 100 (1 - exp(-shift)):
+100 where the base's divergences dominate, -inf where the other's do.

Test. Wilcoxon's signed-rank statistic at a shift t is T(t) = #{Walsh averages > t} (Tukey's
identity), two-sided: exact (the null distribution of T) where n <= 50 and no two r are equal,
else the normal approximation with the tie correction of the groups of equal r. A zero r (a tie)
is kept, not dropped: where t sits on Walsh averages (at t = 0 that is where a pair ties, or where
two pairs' r cancel), T may be anything from #{> t} to #{>= t} as the ties break, and p is the
largest p over that range: a tie never counts for rejection.

Interval. The set of t the test does not reject at alpha: [W_(k), W_(M + 1 - k)], k = M - T_b, with
T_b the largest T whose p is at least alpha (W sorted ascending; k = 0 is the whole line). Since p
depends on T alone and falls as |T - M / 2| grows, 0 lies in the interval exactly when p(0) >= alpha.
The arithmetic is on the sums r_i + r_j, whose sign IEEE addition gets exactly, halved only where
reported.
"""

import math
from functools import lru_cache

import numpy as np
from scipy import stats

from .levels import ALPHA
from .outcomes import drop, lift

EXACT_N = 50            # up to 50 pairs without equal values the null distribution is exact (scipy's rule)


def percent(x):
    """A log ratio as the percent improvement of the other over the base, 100 (1 - exp(-x)); expm1
    keeps the sign of a tiny shift."""
    with np.errstate(over="ignore"):
        return -100.0 * np.expm1(-np.asarray(x, float))


@lru_cache(maxsize=None)
def _null_counts(n):
    """The exact null distribution of T for n pairs without ties, as counts of the 2^n sign patterns
    (exact integers: 2^50 fits a float64's mantissa)."""
    c = np.zeros(n * (n + 1) // 2 + 1, dtype=np.int64)
    c[0] = 1
    for k in range(1, n + 1):
        c[k:] = c[k:] + c[:-k].copy()
    return c


def _tie_term(r):
    """sum over groups of equal values of t^3 - t, along the last axis, and whether any group has t > 1."""
    s = np.sort(r, axis=-1)
    n = s.shape[-1]
    new = np.ones(s.shape, bool)
    new[..., 1:] = s[..., 1:] != s[..., :-1]
    idx = np.broadcast_to(np.arange(n), s.shape)
    first = np.maximum.accumulate(np.where(new, idx, 0), axis=-1)
    last_new = np.ones(s.shape, bool)
    last_new[..., :-1] = new[..., 1:]
    last = np.flip(np.minimum.accumulate(np.flip(np.where(last_new, idx, n), -1), axis=-1), -1)
    t = (last - first + 1).astype(float)
    return np.sum(t * t - 1.0, axis=-1), np.any(t > 1, axis=-1)


def null_p(T, n, ties, exact):
    """Two-sided p of the statistic T of n pairs: exact (2 min(P(T' <= T), P(T' >= T)), at most 1) where
    `exact`, else the normal approximation with variance n (n + 1) (2 n + 1) / 24 - ties / 48."""
    T = np.asarray(T, float)
    M = n * (n + 1) / 2
    var = n * (n + 1) * (2 * n + 1) / 24.0 - np.asarray(ties, float) / 48.0
    with np.errstate(divide="ignore", invalid="ignore"):
        p = 2.0 * stats.norm.sf(np.abs(T - M / 2) / np.sqrt(var))
    ex = np.broadcast_to(np.asarray(exact, bool), p.shape)
    if n <= EXACT_N and ex.any():
        c = _null_counts(n).astype(float)
        cdf, sf = np.cumsum(c), np.cumsum(c[::-1])[::-1]
        k = np.clip(T, 0, M).astype(int)
        pe = np.minimum(1.0, 2.0 * np.minimum(cdf[k], sf[k]) / 2.0 ** n)
        p = np.where(ex, pe, p)
    return np.minimum(p, 1.0)


def counts(r):
    """(#{r_i + r_j > 0}, #{r_i + r_j >= 0}) over i <= j, along the last axis of lifted r, from sorts
    alone (no n^2 sums: `power` tests thousands of resampled studies at once). IEEE addition gets the
    sign of a sum exactly, so these agree with the Walsh sums `shift` sorts."""
    s = np.sort(r, axis=-1)
    n = s.shape[-1]

    def at_most(first_s):
        # sum over i of #{j : s_j <= -s_i} (s first: a stable sort puts an s equal to -s_i before it) or
        # of #{j : s_j < -s_i} (-s first)
        order = np.argsort(np.concatenate([s, -s] if first_s else [-s, s], axis=-1), axis=-1, kind="stable")
        is_s = order < n if first_s else order >= n
        return np.sum(np.cumsum(is_s, axis=-1) * ~is_s, axis=-1)
    # ordered pairs hold each i < j twice and each i = j once
    gt = n * n - at_most(True) + np.sum(s > 0, axis=-1)
    ge = n * n - at_most(False) + np.sum(s >= 0, axis=-1)
    return gt // 2, ge // 2


def walsh_sums(x):
    """The n (n + 1) / 2 sums x_i + x_j, i <= j, of lifted values: twice the Walsh averages."""
    iu = np.triu_indices(len(x))
    return x[iu[0]] + x[iu[1]]


def hodges_lehmann(x):
    """The Hodges-Lehmann shift of lifted values x, the median of the Walsh averages (lifted: `drop` it
    to read a divergence as an infinity)."""
    return float(np.median(walsh_sums(x))) / 2


def _test(r):
    """`test`, and the tie terms of r (`_tie_term`), which the interval's null needs too."""
    r = np.asarray(r, float)
    n = r.shape[-1]
    x = lift(r)
    gt, ge = counts(x)
    ties, tied = _tie_term(x)
    M = n * (n + 1) / 2
    # the T in [gt, ge] nearest the centre: p is largest there
    near = np.where(gt > M / 2, gt, np.where(ge < M / 2, ge, M / 2))
    p = null_p(near, n, ties, ~tied)
    side = np.sign(near - M / 2)
    bad = np.isnan(r).any(axis=-1) | (r == 0).all(axis=-1) | (n < 2)
    return np.where(bad, np.nan, p), np.where(bad, 0.0, side), ties, tied


def test(r):
    """(p, side) of the signed-rank test of shift 0 along the last axis of r (log ratios): side +1 where T
    lies above its null centre (the other arm better), -1 below, 0 where the ties reach the centre (p 1).
    NaN p where fewer than 2 pairs, where any r is NaN, or where every pair ties (no information)."""
    return _test(r)[:2]


def shift(r, alpha=ALPHA):
    """(estimate, lo, hi, p) on the log-ratio scale for one sample r: the Hodges-Lehmann shift, the
    interval that inverts the test at alpha (a 1 - alpha interval), and the test's p (module docstring). NaNs as
    `test` says; the estimate alone where fewer than 2 pairs."""
    r = np.asarray(r, float)
    n = len(r)
    if n == 0 or np.isnan(r).any():
        return (math.nan,) * 4
    x = lift(r)
    S = np.sort(walsh_sums(x))
    est = drop(float(np.median(S)) / 2)       # hodges_lehmann, from the sums the interval needs sorted
    p, _, ties, tied = _test(r)
    p = float(p)
    if math.isnan(p):                 # one pair, or every pair a tie: the estimate is the whole interval
        lo = hi = est if n >= 2 else math.nan
        return est, lo, hi, p
    M = len(S)
    T = np.arange(M // 2, M + 1)
    pT = null_p(T, n, ties, not tied)
    ok = np.flatnonzero(pT >= alpha)
    Tb = int(T[ok[-1]]) if len(ok) else M // 2
    k = M - Tb
    if k == 0:
        return est, -math.inf, math.inf, p
    return est, drop(S[k - 1] / 2), drop(S[M - k] / 2), p


def shift_percent(r, alpha=ALPHA):
    """`shift` of log ratios r with the estimate and the interval as percent improvements (`percent`)."""
    est, lo, hi, p = shift(r, alpha)
    return float(percent(est)), float(percent(lo)), float(percent(hi)), p
