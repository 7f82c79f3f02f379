"""Every seed counted: the outcome rules, the effect sizes, seed planning and the factorial, each
against its definition computed by hand (docs/metrics.md, "Outcomes")."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from lbexp.report import factorial, outcomes
from lbexp.report.stats import (
    holm,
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


def test_improvement_and_log_ratio_by_the_rules():
    pct = outcomes.improvement(BASE, OTHER)
    assert list(pct) == [50.0, -25.0, 20.0, 40.0, -12.5, 100.0, -INF, 0.0]
    r = outcomes.log_ratio(BASE, OTHER)
    assert np.array_equal(r[:5], np.log(BASE[:5]) - np.log(OTHER[:5])) and list(r[5:]) == [INF, -INF, 0.0]
    # equal metrics tie (0 and 0 too); a negative metric has no ratio
    assert list(outcomes.log_ratio([0.0, 2.0, -1.0], [0.0, 2.0, 1.0])[:2]) == [0.0, 0.0]
    assert math.isnan(outcomes.log_ratio([-1.0], [1.0])[0])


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
    assert [r["n"] for r in rows] == [8, 8] and rows[0]["effect"] == paired_improvement(BASE, OTHER)["effect"]
    assert {r["family"] for r in rows} == {"all"} and rows[0]["family_size"] == 3
    ps = [rows[0]["p"], rows[1]["p"], rows[0]["mcnemar_p"]]
    m = 3
    order = np.argsort(ps)
    adj = {}
    run = 0.0
    for i, j in enumerate(order):
        run = max(run, min(1.0, (m - i) * ps[j]))
        adj[j] = run
    assert rows[0]["p_holm"] == adj[0] and rows[1]["p_holm"] == adj[1] and rows[0]["mcnemar_holm"] == adj[2]


def _synthetic_factorial(response, seeds=40, noise=0.01, seed=0, diverges=lambda lv: 0.0, dnn_diverges=lambda lv: 0.0):
    """A summary frame of the factorial's runs: in each cell the Dropout DNN's log ratio to the DNN is
    response(levels) + noise, the DNN's e_rms 100 everywhere; the Dropout DNN diverges with probability
    diverges(levels), independently of its metric."""
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(seeds):
        for lv in factorial.cells():
            shared = dict(zip(("solver.method", "gains.ke", "plant.name"),
                              (("euler", "rk4")[lv[2]], (15.0, 10.5)[lv[3]], ("five_state", "paper")[lv[4]])))
            var = next(v for v, ab in factorial.DROPOUT.items() if ab == tuple(lv[:2]))
            y = response(lv) + noise * rng.normal()
            lost = rng.random() < diverges(lv)
            rows.append({"variant": var, "seed": s, "status": "diverged" if lost else "ok", **shared,
                         **{m: np.nan if lost else 100.0 * math.exp(-y) for m in factorial.METRICS}})
            if lv[0] == 0 and lv[1] == 0:
                lost = rng.random() < dnn_diverges(lv)
                rows.append({"variant": factorial.DNN, "seed": s, "status": "diverged" if lost else "ok", **shared,
                             **{m: np.nan if lost else 100.0 for m in factorial.METRICS}})
    return pd.DataFrame(rows)


def test_the_factorial_recovers_an_additive_model_and_a_planted_interaction(monkeypatch):
    monkeypatch.setattr(factorial, "METRICS", ("e_rms",))        # one metric: the others are the same code
    a = np.array([0.06, -0.03, 0.1, 0.0, 0.04])
    rows, _ = factorial.tables(_synthetic_factorial(lambda lv: 0.2 + a @ lv, noise=0.005))
    e = {r["effect"]: r for r in rows if r["part"] == "performance"}
    for f, want in zip(factorial.FACTORS, a):
        assert e[f]["estimate"] == pytest.approx(want, abs=0.005) and e[f]["lo"] <= e[f]["estimate"] <= e[f]["hi"]
    for name, r in e.items():
        if " x " in name:
            assert abs(r["estimate"]) < 0.005 and r["lo"] <= 0.0 <= r["hi"] or r["p_holm"] > 0.05, name
    assert e["solver"]["p_holm"] < 0.01 and e["solver"]["same_sign"] == 16 and e["gains"]["p_holm"] > 0.05
    # nothing diverged: every failure effect is 0, and no test of it rejects
    assert all(r["estimate"] == 0.0 and not r["p_holm"] < 0.05 for r in rows if r["part"] == "failure")
    # a planted interaction: c more where masks and solver are both changed; its effect is c / 2
    c = 0.08
    rows, _ = factorial.tables(_synthetic_factorial(lambda lv: 0.2 + a @ lv + c * lv[0] * lv[2], noise=0.005, seed=1))
    e = {r["effect"]: r for r in rows if r["part"] == "performance"}
    assert e["masks x solver"]["estimate"] == pytest.approx(c / 2, abs=0.005) and e["masks x solver"]["p_holm"] < 0.01
    assert e["masks"]["estimate"] == pytest.approx(a[0] + c / 2, abs=0.005)
    assert abs(e["gamma x setup"]["estimate"]) < 0.005


def test_the_factorial_finds_a_failure_factor_on_failure_and_a_performance_factor_on_performance(monkeypatch):
    """masks changed makes the Dropout DNN diverge on half the seeds and changes nothing else; solver
    changed improves its ratio where it finishes by 0.1 and changes no divergence."""
    monkeypatch.setattr(factorial, "METRICS", ("e_rms",))
    df = _synthetic_factorial(lambda lv: 0.2 + 0.1 * lv[2], seeds=60, noise=0.05, diverges=lambda lv: 0.5 * lv[0])
    rows, cellv = factorial.tables(df)
    e = {(r["part"], r["effect"]): r for r in rows}
    fail, perf = e["failure", "masks"], e["performance", "solver"]
    # the Dropout DNN's reduction of the divergence rate falls by 50 points where masks change
    assert fail["estimate"] == pytest.approx(-50.0, abs=8) and fail["p_holm"] < 0.01 and fail["hi"] < 0
    assert perf["estimate"] == pytest.approx(0.1, abs=0.02) and perf["p_holm"] < 0.01 and perf["lo"] > 0
    assert not e["performance", "masks"]["p_holm"] < 0.05 and not e["failure", "solver"]["p_holm"] < 0.05
    acts = factorial.acts_on(rows)
    assert acts["masks"] == "failure" and acts["solver"] == "performance (e_rms)" and acts["gains"] == "neither"
    # the failure family is the failure effects alone: its Holm is theirs
    fr = [r for r in rows if r["part"] == "failure"]
    assert [r["p_holm"] for r in fr] == list(holm([r["p"] for r in fr]))
    # the cells: the failure value is the discordance's mean, in points
    changed = factorial.cells()[:, 0] == 1
    assert cellv["failure"][changed] == pytest.approx(-100.0 * cellv["dropout_diverged"][changed] / 60, rel=1e-15)


def test_the_factorials_performance_part_uses_the_contexts_where_both_arms_finish(monkeypatch):
    """Where the DNN diverges on every seed (Euler with the gains changed), no pair finishes: those cells
    have no performance value, and each effect is the mean over the contexts whose cells all have one."""
    monkeypatch.setattr(factorial, "METRICS", ("e_rms",))
    df = _synthetic_factorial(lambda lv: 0.2 + 0.1 * lv[4], noise=0.005, dnn_diverges=lambda lv: float(lv[2] == 0 and lv[3] == 1))
    rows, cellv = factorial.tables(df)
    e = {(r["part"], r["effect"]): r for r in rows}
    setup = e["performance", "setup"]
    # the setup's 16 contexts of (masks, gamma, solver, gains): the 4 at Euler with the gains changed are out
    assert setup["contexts"] == 12 and setup["same_sign"] == 12
    assert setup["estimate"] == pytest.approx(0.1, abs=0.005) and setup["p_holm"] < 0.01
    assert e["performance", "gains"]["contexts"] == 8 and e["performance", "solver x gains"]["contexts"] == 0
    assert math.isnan(e["performance", "solver x gains"]["estimate"])
    # the failure part has every cell: gains at Euler moves the DNN's divergence rate by 100 points
    assert e["failure", "gains"]["contexts"] == 16 and e["failure", "gains"]["estimate"] == pytest.approx(50.0)
    names, W, used = factorial.contrasts(factorial.cells())
    assert used == [16] * 5 + [8] * 10                     # every cell: Yates' contrasts
    x = 2 * factorial.cells() - 1
    assert np.allclose(W[0], 2 / 32 * x[:, 0]) and np.allclose(W[5], 2 / 32 * x[:, 0] * x[:, 1])


def test_the_factorial_failure_part_counts_a_pair_where_both_diverged_as_no_discordance():
    dnn = np.array([[INF, INF, 1.0, 1.0]]).T
    drop = np.array([[INF, 1.0, INF, 1.0]]).T
    assert list(factorial.failure_response(dnn, drop)[:, 0]) == [0.0, 1.0, -1.0, 0.0]
    L = factorial.performance_response(dnn, drop)
    assert np.isnan(L[:3, 0]).all() and L[3, 0] == 0.0


def test_the_factorials_interval_excludes_zero_exactly_when_its_p_is_below_alpha():
    rng = np.random.default_rng(4)
    for _ in range(200):
        R = int(rng.integers(20, 400))
        boot = rng.normal(rng.normal(0, 1.5), 1.0, (R, 1))
        boot[rng.random(R) < 0.01] = np.nan
        lo, hi, p = factorial.bootstrap_test(boot, np.array([0.0]))
        if not math.isnan(p[0]):
            assert (lo[0] > 0 or hi[0] < 0) == (p[0] < 0.05)


def test_the_factorial_pairs_each_cell_with_its_own_dnn_run():
    df = _synthetic_factorial(lambda lv: 0.1 * lv[4], noise=0.0)
    # the DNN of the paper setup does worse: every paper-setup cell's ratio moves, no other
    paper = (df["variant"] == factorial.DNN) & (df["plant.name"] == "paper")
    df.loc[paper, "e_rms"] = 200.0
    dnn, drop, levels, seeds = factorial.responses(df, "e_rms")
    assert np.array_equal(dnn[0], np.where(levels[:, 4] == 1, 200.0, 100.0)) and len(seeds) == 40
    L = factorial.performance_response(dnn, drop)
    assert np.allclose(L, np.where(levels[:, 4] == 1, math.log(200 / (100 * math.exp(-0.1))), 0.0))
    with pytest.raises(Exception, match="one run per seed"):
        factorial.responses(pd.concat([df, df.iloc[:1]]), "e_rms")


def test_paired_takes_the_common_seeds_in_order_and_marks_every_divergence():
    # each side holds a seed the other lacks (A 5, B 9): neither is a pair
    a = pd.DataFrame({"seed": [3, 1, 5, 2], "e_rms": [2.0, np.nan, 7.0, 4.0], "status": ["ok", "diverged", "ok", "ok"]})
    b = pd.DataFrame({"seed": [2, 3, 1, 9], "e_rms": [np.nan, 1.0, 5.0, 1.0],
                      "status": ["diverged", "ok", "ok", "ok"]})
    r, fixed = outcomes.paired(a.set_index("seed"), b.set_index("seed"), "e_rms")
    # seeds 1, 2, 3: only A diverged, only B diverged, both finished
    assert list(r) == [INF, -INF, math.log(2.0)] and list(fixed) == [True, True, False]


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


def test_a_factorial_interval_contains_its_estimate_where_only_rounding_put_it_outside():
    """The bound of a bootstrap interval that lies an ulp past the estimate (the same contrast summed
    in another order) is the estimate; a bound truly past it (a skewed bootstrap) is left as it is."""
    boot = np.tile(np.linspace(0.0, 1.0, 401), (3, 1)).T + np.array([1.0, 0.5, -3.0])
    lo0, hi0, _ = factorial.bootstrap_test(boot, np.zeros(3))
    est = np.array([np.nextafter(lo0[0], -np.inf), lo0[1] - 0.3, np.nextafter(hi0[2], np.inf)])
    lo, hi, _ = factorial.bootstrap_test(boot, est)
    assert lo[0] == est[0] and hi[0] == hi0[0]              # rounding: snapped onto it
    assert lo[1] == lo0[1] > est[1]                          # truly outside: the test's interval, unchanged
    assert hi[2] == est[2] and lo[2] == lo0[2]
    assert np.all(lo <= hi)
