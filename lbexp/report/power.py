"""Seeds planned: how many seeds a paired comparison needs to detect an improvement, from the study's
own pairs (Colas et al. 2018, "How many random seeds?"), and the smallest improvement a study's
seeds could detect.

The population is the study's per-seed log ratios (outcomes.log_ratio: every seed counted), its
finished pairs shifted by one constant so that the population's Hodges-Lehmann shift is the effect
to detect; a pair with a divergence keeps its outcome (+inf, -inf or 0), since a shift of the size
of an effect does not undo a failure. A study of N seeds is N draws with replacement from it,
tested by the reports' own test on the reports' own scale, through the same function
(signed_rank.test); it detects the effect where p < alpha and the test's side is the effect's, that
is where the reports' interval excludes 0 on the effect's side. alpha is the level of one test:
for a test in a Holm family of m, Holm's first step tests at alpha / m (`corrected`). Power is the
share of RESAMPLES such studies that detect, on common random numbers (the same draws for every N
and effect, so that power is smooth in both).
"""

import math

import numpy as np

from ..errors import UserError
from .compare import check_metrics, side_names, sides
from .levels import ALPHA, POWER
from .outcomes import lift, paired
from .signed_rank import hodges_lehmann, percent, test

RESAMPLES = 2000
SEED = 0                  # the resampling stream: fixed, so that a plan is the same when asked again
N_MAX = 4096              # seeds beyond which `seeds_needed` says "more than"
N_MIN = 6                 # below 6 pairs a two-sided signed-rank p cannot reach 0.05
EFFECT_MAX = 99.9         # percent: the largest improvement planned (100 % is a log ratio of +inf)


def corrected(alpha, family_size=1):
    """The level one test of a Holm family of `family_size` meets at its first step: alpha / m."""
    return alpha / family_size


def log_effect(effect):
    """A percent improvement as the log ratio it means: -log(1 - effect / 100) (`percent` inverted)."""
    return -math.log1p(-effect / 100.0)


def shifted(r, fixed, effect):
    """r (log ratios) with its entries not `fixed` moved by one constant c so that the population's
    Hodges-Lehmann shift is `effect` (a log ratio); None where no c can (the fixed pairs hold it)."""
    r, fixed = np.asarray(r, float), np.asarray(fixed, bool)
    if fixed.all():
        return None
    x = lift(r)

    def hl(c):
        return hodges_lehmann(np.where(fixed, x, x + c))
    lo, hi = -100.0, 100.0            # log ratios: a factor e^100 is beyond any metric
    if not hl(lo) <= effect <= hl(hi):
        return None
    for _ in range(200):               # the shift is non-decreasing in c: bisection to the last bit
        mid = 0.5 * (lo + hi)
        if hl(mid) < effect:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * max(1.0, abs(hi)):
            break
    return np.where(fixed, r, r + hi)


def power_at(pop, n, alpha, effect, resamples=RESAMPLES, seed=SEED):
    """The share of `resamples` studies of n pairs drawn from `pop` whose test detects an effect of
    `effect`'s sign at alpha."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(pop), size=(resamples, n))
    p, side = test(np.asarray(pop, float)[idx])
    return float(np.mean((p < alpha) & (side == np.sign(effect))))


def seeds_needed(r, fixed, effect, alpha=ALPHA, power=POWER, resamples=RESAMPLES):
    """The fewest seeds at which the paired test at alpha detects `effect` (percent) with `power`: an
    int, None where the effect cannot be the population's shift, math.inf where more than N_MAX."""
    e = log_effect(effect)
    pop = shifted(r, fixed, e)
    if pop is None:
        return None
    n = N_MIN
    while power_at(pop, n, alpha, e, resamples) < power:
        if n >= N_MAX:
            return math.inf
        n = min(2 * n, N_MAX)
    lo, hi = max(N_MIN - 1, n // 2), n          # power(lo) < target <= power(hi), or lo below the start
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if power_at(pop, mid, alpha, e, resamples) >= power:
            hi = mid
        else:
            lo = mid
    return hi


def smallest_effect(r, fixed, n, alpha=ALPHA, power=POWER, resamples=RESAMPLES, tol=0.05):
    """The smallest improvement (percent, > 0) that n seeds detect with `power` at alpha, to `tol`
    points; math.inf where not even EFFECT_MAX % (or the largest the population admits) is detected."""
    def detects(effect):
        pop = shifted(r, fixed, log_effect(effect))
        return pop is not None and power_at(pop, n, alpha, 1.0, resamples) >= power
    if n < N_MIN or not detects(EFFECT_MAX):
        return math.inf
    lo, hi = 0.0, EFFECT_MAX
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if detects(mid):
            hi = mid
        else:
            lo = mid
    return hi


def observed(r):
    """The population's own shift, as a percent improvement (what `lbexp power` prints beside its plan)."""
    return float(percent(hodges_lehmann(lift(np.asarray(r, float)))))


def plan(store, studies, metric, effect, power=POWER, alpha=ALPHA, where=(), where_a=(), where_b=(), pair_by=(),
         family_size=1):
    """`lbexp power`: (the seeds needed to detect `effect` % with `power` by one test at `alpha` /
    `family_size` (Holm's first step over a family of that many tests), the smallest effect the study's
    own N detects so, N, failures, the observed effect, the test's level, notes)."""
    metric = check_metrics([metric])[0]
    if not (math.isfinite(effect) and effect != 0 and -1000 <= effect <= EFFECT_MAX):
        raise UserError(f"must be a non-zero percent improvement in [-1000, {EFFECT_MAX:g}], got {effect:g}",
                        "--effect")
    if not 0 < power < 1:
        raise UserError(f"must be in (0, 1), got {power:g}", "--power")
    if not 0 < alpha < 1:
        raise UserError(f"must be in (0, 1), got {alpha:g}", "--alpha")
    if not (isinstance(family_size, int) and family_size >= 1):
        raise UserError(f"must be a whole number of tests, at least 1, got {family_size!r}", "--family-size")
    a, b, notes = sides(store, studies, pair_by, where, where_a, where_b)
    r, fixed = paired(a, b, metric)
    if np.isnan(r).any():
        raise UserError(f"{metric} has no ratio in some pairs (NaN or negative values); choose another", "--metric")
    level = corrected(alpha, family_size)
    need = seeds_needed(r, fixed, effect, level, power)
    least = smallest_effect(r, fixed, len(r), level, power)
    return {"needed": need, "smallest": least, "n": len(r), "failures": int(fixed.sum()), "alpha_test": level,
            "effect": observed(r), "names": side_names(studies, where_a, where_b)}, notes


def lines(out, metric, effect, power=POWER, alpha=ALPHA, family_size=1):
    """What `lbexp power` prints of plan()'s answer `out`."""
    a, b = out["names"]
    need, least = out["needed"], out["smallest"]
    level = f"alpha {alpha:g}" + (f" over {family_size} tests (one test at {out['alpha_test']:.3g})"
                                   if family_size > 1 else "")
    said = [f"{b} against {a}, {metric}: {out['n']} pairs, {out['failures']} with a failure; observed effect "
            f"{out['effect']:.1f} % (Hodges-Lehmann shift of the log ratios)"]
    if need is None:
        said.append(f"an improvement of {effect:g} % cannot be these pairs' shift: their divergences hold it")
    elif need == math.inf:
        said.append(f"seeds needed to detect {effect:g} % with {power:g} power at {level}: more than {N_MAX}")
    else:
        said.append(f"seeds needed to detect {effect:g} % with {power:g} power at {level}: {need}")
    said.append(f"smallest improvement these {out['n']} seeds detect with {power:g} power at {level}: "
                + (f"{least:.1f} %" if math.isfinite(least) else f"none up to {EFFECT_MAX:g} %"))
    return said
