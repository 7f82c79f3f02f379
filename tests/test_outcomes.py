"""Every seed counted: the outcome rules, the effect sizes, seed planning and the factorial, each
against its definition computed by hand (docs/metrics.md, "Outcomes")."""

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from lbexp.report import factorial, outcomes, power
from lbexp.report.stats import (
    iqm,
    iqm_ci,
    mcnemar,
    median_ci,
    paired_improvement,
    paired_table,
    prob_improvement,
    tail,
    wilson,
)

INF = math.inf


def _frame(values, status):
    return pd.DataFrame({"e_rms": values, "status": status})


def test_a_diverged_run_scores_worse_than_every_finished_one():
    x = outcomes.scores(_frame([1.0, np.nan, 1e6], ["ok", "diverged", "ok"]), "e_rms")
    assert x[1] == INF and x[1] > x[2] and x[0] == 1.0
    with pytest.raises(ValueError, match="no outcome"):
        outcomes.scores(_frame([1.0], ["failed"]), "e_rms")


# eight pairs: five finished, one where only the base diverged, one where only the other did, one where both did
BASE = np.array([2.0, 4.0, 5.0, 10.0, 8.0, INF, 3.0, INF])
OTHER = np.array([1.0, 5.0, 4.0, 6.0, 9.0, 2.0, INF, INF])


def test_improvement_and_difference_by_the_rules():
    pct = outcomes.improvement(BASE, OTHER)
    assert list(pct) == [50.0, -25.0, 20.0, 40.0, -12.5, 100.0, -INF, 0.0]
    d = outcomes.difference(BASE, OTHER)
    assert list(d) == [1.0, -1.0, 1.0, 4.0, -1.0, INF, -INF, 0.0]


def test_median_ranks_and_p_computed_by_hand():
    r = paired_improvement(BASE, OTHER)
    # sorted: -inf, -25, -12.5, 0, 20, 40, 50, 100: the median is (0 + 20) / 2
    assert r["median"] == 10.0 and r["n"] == 8 and r["failures"] == 3
    assert r["base_diverged"] == 2 and r["other_diverged"] == 2
    assert r["share"] == 4 / 8
    # signed ranks of d without the zero: |d| = 1, 1, 1, 4, 1, inf, inf -> ranks 2.5 x4, 5, 6.5 x2
    d = np.array([1.0, -1.0, 1.0, 4.0, -1.0, INF, -INF])
    ranks = np.array([2.5, 2.5, 2.5, 5.0, 2.5, 6.5, 6.5])
    w_plus = ranks[d > 0].sum()
    assert w_plus == 2.5 + 2.5 + 5 + 6.5
    # ties: the normal approximation with the tie correction, written out (scipy's default for ties)
    n = 7
    mean = n * (n + 1) / 4
    ties = [4, 1, 2]                                  # groups of equal |d|
    var = n * (n + 1) * (2 * n + 1) / 24 - sum(t ** 3 - t for t in ties) / 48
    z = (min(w_plus, ranks.sum() - w_plus) - mean) / math.sqrt(var)
    p_hand = 2 * stats.norm.cdf(z)
    # with ties the report takes the normal approximation with the tie correction
    assert r["p"] == pytest.approx(p_hand, rel=1e-12)
    # which stays close to the exact permutation test over the 2^7 sign flips of the mid-ranks
    allw = np.array([ranks[np.array(signs, bool)].sum() for signs in itertools.product((0, 1), repeat=n)])
    p_perm = min(1.0, 2 * min(np.mean(allw <= w_plus), np.mean(allw >= w_plus)))
    assert abs(r["p"] - p_perm) < 0.15
    # survivors: the five finished pairs alone
    assert r["surv_n"] == 5 and r["surv_median"] == 20.0
    assert r["surv_p"] == stats.wilcoxon(BASE[:5] - OTHER[:5], method="approx").pvalue      # |d| ties


def test_exact_signed_rank_p_by_enumeration_with_one_sided_divergences():
    # no ties: |d| distinct, one pair where only the other arm diverged (the largest |d|)
    b = np.array([3.0, 5.0, 2.0, 7.0, 4.0, 9.0])
    o = np.array([2.5, 3.0, 2.9, 3.6, 4.2, INF])
    r = paired_improvement(b, o)
    d = np.array([0.5, 2.0, -0.9, 3.4, -0.2, -INF])
    ranks = stats.rankdata(np.abs(d))
    w = ranks[d > 0].sum()
    allw = [sum(rk for rk, s in zip(ranks, signs) if s) for signs in itertools.product((0, 1), repeat=6)]
    p = min(1.0, 2 * min(np.mean([x <= w for x in allw]), np.mean([x >= w for x in allw])))
    assert r["p"] == pytest.approx(p, rel=1e-12)
    assert r["median"] == pytest.approx((100 * 0.5 / 3 - 5.0) / 2, rel=1e-12)      # between 16.7 and -5


def test_the_median_of_outcomes_maps_a_divergence_back():
    # over half the pairs lost to the other arm's divergence: the median is -inf, not the finite stand-in
    assert outcomes.median([-INF, -INF, 1.0]) == -INF and outcomes.median([INF, 2.0, 1.0]) == 2.0


def test_median_ci_brackets_infinite_medians():
    m, lo, hi = median_ci(np.array([-INF, -INF, -INF, 1.0, 2.0]))
    assert m == -INF and lo == -INF and hi <= 2.0
    m, lo, hi = median_ci(np.array([1.0, 2.0, 3.0]))
    assert lo <= m <= hi and math.isfinite(lo)


def test_mcnemar_is_the_binomial_test_of_the_discordant_pairs():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.random(40) < 0.3, rng.random(40) < 0.4
        n01, n10 = int(np.sum(a & ~b)), int(np.sum(b & ~a))
        want = stats.binomtest(n01, n01 + n10, 0.5).pvalue if n01 + n10 else math.nan
        got = mcnemar(a, b)
        assert (got == want) or (math.isnan(got) and math.isnan(want))
    assert math.isnan(mcnemar([True, False], [True, False]))         # no discordant pair: no test


def test_wilson_bounds_equal_the_formula():
    z = stats.norm.ppf(0.975)
    for k, n in ((0, 10), (3, 10), (27, 100), (100, 100), (1, 1)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        rate, lo, hi = wilson(k, n)
        assert rate == p and lo == pytest.approx(centre - half, abs=1e-12) and hi == pytest.approx(centre + half,
                                                                                                   abs=1e-12)
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_probability_of_improvement_counts_ties_half():
    b = np.array([2.0, 3.0, INF, INF, 1.0, 5.0])
    o = np.array([1.0, 3.0, INF, 2.0, INF, 6.0])
    # wins: o < b at 0 and 3, ties at 1 (equal) and 2 (both diverged), losses at 4 and 5
    p, lo, hi = prob_improvement(b, o)
    assert p == (1 + 0.5 + 0.5 + 1 + 0 + 0) / 6 and lo <= p <= hi


def test_iqm_and_tail_are_their_formulas():
    x = np.array([5.0, 1.0, 3.0, 8.0, 2.0, 9.0, 4.0, 7.0])
    # the middle half of 8 sorted values: the 3rd to the 6th
    assert iqm(x) == pytest.approx(np.mean(np.sort(x)[2:6]), rel=1e-15)
    assert tail(x) == pytest.approx(np.quantile(x, 0.9), rel=1e-15)
    # one divergence in eight: inside the trimmed quarter, so the IQM is finite and the same as with a large value
    assert iqm(np.append(x[:7], INF)) == iqm(np.append(x[:7], 1e9))
    # three in eight: more than a quarter, the IQM is a divergence; the 90th percentile too
    y = np.array([1.0, 2.0, 3.0, 4.0, 5.0, INF, INF, INF])
    assert iqm(y) == INF and tail(y) == INF
    m, lo, hi = iqm_ci(x)
    assert lo <= m <= hi


def test_paired_table_counts_every_seed_and_holm_covers_mcnemar_once():
    b = pd.DataFrame({"seed": range(8), "e_rms": BASE, "ferr_rms": BASE, "status": ["diverged" if v == INF else "ok"
                                                                               for v in BASE]}).set_index("seed")
    o = pd.DataFrame({"seed": range(8), "e_rms": OTHER, "ferr_rms": OTHER, "status": ["diverged" if v == INF else "ok"
                                                                               for v in OTHER]}).set_index("seed")
    b.loc[b["status"] == "diverged", ["e_rms", "ferr_rms"]] = np.nan       # as the store keeps them
    o.loc[o["status"] == "diverged", ["e_rms", "ferr_rms"]] = np.nan
    rows = paired_table([({}, b, o)], ["e_rms", "ferr_rms"])
    assert [r["n"] for r in rows] == [8, 8] and rows[0]["median"] == 10.0
    ps = [rows[0]["p"], rows[1]["p"], rows[0]["mcnemar_p"]]
    m = 3
    order = np.argsort(ps)
    adj = {}
    run = 0.0
    for i, j in enumerate(order):
        run = max(run, min(1.0, (m - i) * ps[j]))
        adj[j] = run
    assert rows[0]["p_holm"] == adj[0] and rows[1]["p_holm"] == adj[1] and rows[0]["mcnemar_holm"] == adj[2]


def _t_sample_size(delta, sd, alpha=0.05, power_=0.8):
    for n in range(2, 10000):
        df, nc = n - 1, delta / sd * math.sqrt(n)
        tc = stats.t.ppf(1 - alpha / 2, df)
        if 1 - stats.nct.cdf(tc, df, nc) + stats.nct.cdf(-tc, df, nc) >= power_:
            return n


@pytest.mark.parametrize("delta", [0.5, 0.8])
def test_power_on_normal_pairs_gives_the_paired_t_sample_size(delta):
    rng = np.random.default_rng(11)
    d = rng.normal(0.0, 1.0, 3000)
    need = power.seeds_needed(d, np.zeros(len(d), bool), delta)
    # the population lbexp resamples: shifted so that its median is delta; the paired t test of the same
    # population needs the sample size of its mean. The signed-rank test's efficiency under normality is
    # 3/pi of the t test's: within 10 %
    pop = power.shifted(d, np.zeros(len(d), bool), delta)
    want = _t_sample_size(pop.mean(), pop.std(ddof=1))
    assert abs(need - want) <= 0.1 * want, (need, want)
    # and the smallest effect the t sample size detects is about delta
    least = power.smallest_effect(d, np.zeros(len(d), bool), need)
    assert least == pytest.approx(delta, rel=0.1)


def test_power_keeps_divergences_fixed_and_refuses_an_impossible_median():
    pct = np.array([10.0, 20.0, 30.0, -INF, -INF, -INF, -INF])
    fixed = np.isinf(pct)
    assert power.shifted(pct, fixed, 5.0) is None       # four of seven pairs are fixed at -inf
    pop = power.shifted(pct[:5], fixed[:5], 50.0)
    assert np.median(outcomes.lift(pop)) == pytest.approx(50.0) and (pop[3:] == -INF).all()
    assert power.seeds_needed(pct, fixed, 5.0) is None


def _synthetic_factorial(response, seeds=40, noise=1.0, seed=0):
    """A summary frame of the factorial's runs whose Dropout DNN improvement in each cell is
    response(levels) + noise, the DNN's e_rms 100 everywhere."""
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(seeds):
        for lv in factorial.cells():
            shared = dict(zip(("solver.method", "gains.ke", "plant.name"),
                              (("euler", "rk4")[lv[2]], (15.0, 10.5)[lv[3]], ("five_state", "paper")[lv[4]])))
            var = next(v for v, ab in factorial.DROPOUT.items() if ab == tuple(lv[:2]))
            y = response(lv) + noise * rng.normal()
            rows.append({"variant": var, "seed": s, "status": "ok", **shared,
                         **{m: 100.0 - y for m in factorial.METRICS}})
            if lv[0] == 0 and lv[1] == 0:
                rows.append({"variant": factorial.DNN, "seed": s, "status": "ok", **shared,
                             **{m: 100.0 for m in factorial.METRICS}})
    return pd.DataFrame(rows)


def test_the_factorial_recovers_an_additive_model_and_a_planted_interaction(monkeypatch):
    monkeypatch.setattr(factorial, "METRICS", ("e_rms",))        # one metric: the others are the same code
    a = np.array([6.0, -3.0, 10.0, 0.0, 4.0])
    rows, _ = factorial.tables(_synthetic_factorial(lambda lv: 20.0 + a @ lv, noise=0.5))
    e = {r["effect"]: r for r in rows if r["metric"] == "e_rms"}
    for f, want in zip(factorial.FACTORS, a):
        assert e[f]["estimate"] == pytest.approx(want, abs=0.5) and e[f]["lo"] <= e[f]["estimate"] <= e[f]["hi"]
    for name, r in e.items():
        if " x " in name:
            assert abs(r["estimate"]) < 0.5 and r["lo"] <= 0.0 <= r["hi"] or r["p_holm"] > 0.05, name
    assert e["solver"]["p_holm"] < 0.01 and e["solver"]["same_sign"] == 16 and e["gains"]["p_holm"] > 0.05
    # a planted interaction: c more where masks and solver are both changed; its effect is c / 2
    c = 8.0
    rows, _ = factorial.tables(_synthetic_factorial(lambda lv: 20.0 + a @ lv + c * lv[0] * lv[2], noise=0.5, seed=1))
    e = {r["effect"]: r for r in rows if r["metric"] == "e_rms"}
    assert e["masks x solver"]["estimate"] == pytest.approx(c / 2, abs=0.5) and e["masks x solver"]["p_holm"] < 0.01
    assert e["masks"]["estimate"] == pytest.approx(a[0] + c / 2, abs=0.5)
    assert abs(e["gamma x setup"]["estimate"]) < 0.5


def test_the_factorial_pairs_each_cell_with_its_own_dnn_run():
    df = _synthetic_factorial(lambda lv: 10.0 * lv[4], noise=0.0)
    # the DNN of the paper setup does worse: every paper-setup cell's improvement moves, no other
    paper = (df["variant"] == factorial.DNN) & (df["plant.name"] == "paper")
    df.loc[paper, "e_rms"] = 200.0
    Y, levels, seeds, div = factorial.responses(df, "e_rms")
    want = np.where(levels[:, 4] == 1, 100 * (200 - 90) / 200, 0.0)
    assert np.allclose(Y, want) and len(seeds) == 40 and not div.any()
    with pytest.raises(Exception, match="one run per seed"):
        factorial.responses(pd.concat([df, df.iloc[:1]]), "e_rms")


def test_power_counts_only_detections_of_the_effects_sign():
    rng = np.random.default_rng(2)
    pop = power.shifted(rng.normal(0.0, 10.0, 2000), np.zeros(2000, bool), 10.0)      # median +10 %
    assert power.power_at(pop, 30, 0.05, 10.0) > 0.9
    # the same population read as a degradation: a significant test of an improvement is no detection of it
    assert power.power_at(pop, 30, 0.05, -10.0) < 0.01


def test_paired_takes_the_common_seeds_in_order_and_marks_every_divergence():
    a = pd.DataFrame({"seed": [3, 1, 2], "e_rms": [2.0, np.nan, 4.0], "status": ["ok", "diverged", "ok"]})
    b = pd.DataFrame({"seed": [2, 3, 1, 9], "e_rms": [np.nan, 1.0, 5.0, 1.0],
                      "status": ["diverged", "ok", "ok", "ok"]})
    pct, fixed = outcomes.paired(a.set_index("seed"), b.set_index("seed"), "e_rms")
    # seeds 1, 2, 3: only A diverged, only B diverged, both finished
    assert list(pct) == [100.0, -INF, 50.0] and list(fixed) == [True, True, False]


def test_the_boundary_sentences_at_exactly_a_tenth_and_exactly_half():
    """docs/metrics.md: p90 is inf where at least a tenth diverged, and a median is -inf where at least
    half the pairs lost the second arm; both at exactly the boundary, for several sizes."""
    from lbexp.report.stats import tail
    for n in (10, 20, 30, 100, 101):
        k = math.ceil(n / 10)
        x = np.concatenate([np.linspace(1.0, 2.0, n - k), np.full(k, np.inf)])
        assert tail(x) == np.inf, n
        y = np.concatenate([np.linspace(1.0, 2.0, n - k + 1), np.full(k - 1, np.inf)])
        assert np.isfinite(tail(y)), n
    for n in (10, 100, 11):
        k = math.ceil(n / 2)
        pct = np.concatenate([np.full(k, -np.inf), np.linspace(1.0, 5.0, n - k)])
        assert outcomes.median(pct) == -np.inf, n
        pct = np.concatenate([np.full(k - 1, -np.inf), np.linspace(1.0, 5.0, n - k + 1)])
        assert np.isfinite(outcomes.median(pct)), n
