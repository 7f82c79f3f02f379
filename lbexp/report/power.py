"""Seeds planned: how many seeds a paired comparison needs to detect an improvement, from the study's
own pairs (Colas et al. 2018, "How many random seeds?"), and the smallest improvement a study's
seeds could detect.

The population is the study's per-seed percent improvements (outcomes.improvement: every seed
counted), its finished pairs shifted by one constant so that the population's median is the
effect to detect; a pair with a divergence keeps its outcome (+100, -inf or 0), since a shift of
the size of an effect does not undo a failure. A study of N seeds is N draws with replacement
from it, tested as the reports test (two-sided Wilcoxon signed-rank, zeros dropped); it detects
the effect where p < alpha and the sample median has the effect's sign. Power is the share of
RESAMPLES such studies that detect, on common random numbers (the same draws for every N and
effect, so that power is smooth in both).
"""

import math

import numpy as np
from scipy import stats

from .outcomes import lift

RESAMPLES = 2000
SEED = 0                  # the resampling stream: fixed, so that a plan is the same when asked again
N_MAX = 4096              # seeds beyond which `seeds_needed` says "more than"
N_MIN = 6                 # below 6 pairs a two-sided signed-rank p cannot reach 0.05


def shifted(pct, fixed, effect):
    """pct with its entries not `fixed` moved by one constant c so that the median is `effect`;
    None where no c can (over half the pairs are fixed below or above it)."""
    pct, fixed = np.asarray(pct, float), np.asarray(fixed, bool)
    if fixed.all():
        return None

    def med(c):
        return float(np.median(lift(np.where(fixed, pct, pct + c))))
    lo, hi = -1e6, 1e6
    if not med(lo) <= effect <= med(hi):
        return None
    for _ in range(200):               # the median is non-decreasing in c: bisection to the last bit
        mid = 0.5 * (lo + hi)
        if med(mid) < effect:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * max(1.0, abs(hi)):
            break
    return np.where(fixed, pct, pct + hi)


def power_at(pop, n, alpha, effect, resamples=RESAMPLES, seed=SEED):
    """The share of `resamples` studies of n pairs drawn from `pop` that detect an effect of `effect`'s sign."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(pop), size=(resamples, n))
    sample = lift(pop)[idx]
    with np.errstate(invalid="ignore", divide="ignore"):
        # what scipy's "auto" picks without ties: exact to 50 pairs, the normal approximation beyond (auto
        # turns to a permutation test per row where a resample repeats a value, minutes for 2000 rows)
        p = stats.wilcoxon(sample, axis=1, method="exact" if n <= 50 else "approx").pvalue
    sign = np.sign(np.median(sample, axis=1))
    return float(np.mean((p < alpha) & (sign == np.sign(effect))))


def seeds_needed(pct, fixed, effect, alpha=0.05, power=0.8, resamples=RESAMPLES):
    """The fewest seeds at which the paired test detects `effect` with `power`: an int, None where
    the effect cannot be made the median, math.inf where more than N_MAX would be needed."""
    pop = shifted(pct, fixed, effect)
    if pop is None:
        return None
    n = N_MIN
    while power_at(pop, n, alpha, effect, resamples) < power:
        if n >= N_MAX:
            return math.inf
        n = min(2 * n, N_MAX)
    lo, hi = max(N_MIN - 1, n // 2), n          # power(lo) < target <= power(hi), or lo below the start
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if power_at(pop, mid, alpha, effect, resamples) >= power:
            hi = mid
        else:
            lo = mid
    return hi


def smallest_effect(pct, fixed, n, alpha=0.05, power=0.8, resamples=RESAMPLES, tol=0.05):
    """The smallest improvement (percent, > 0) that n seeds detect with `power`, to `tol` points;
    math.inf where not even +100 % (or the largest the population admits) is detected."""
    def detects(effect):
        pop = shifted(pct, fixed, effect)
        return pop is not None and power_at(pop, n, alpha, effect, resamples) >= power
    if n < N_MIN or not detects(100.0):
        return math.inf
    lo, hi = 0.0, 100.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if detects(mid):
            hi = mid
        else:
            lo = mid
    return hi
