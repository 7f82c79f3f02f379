"""The paired procedure (report/signed_rank.py), the declared Holm families and seed planning at a
corrected level, each against its definition written out (docs/metrics.md, "Paired comparisons")."""

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from lbexp.report import outcomes, paper, power, signed_rank
from lbexp.report.stats import holm, paired_improvement, paired_table

INF = math.inf
DATA = Path(__file__).parent / "data" / "main_job"


def _walsh(r):
    """Every Walsh average (r_i + r_j) / 2, i <= j, by enumeration (finite r only)."""
    return np.array([(r[i] + r[j]) / 2 for i in range(len(r)) for j in range(i, len(r))])


def _null(n):
    """Every value of T = the sum of the positive ranks of n untied pairs, by enumerating the 2^n signs."""
    return np.array([sum(k + 1 for k in range(n) if s[k]) for s in itertools.product((0, 1), repeat=n)])


def _exact_p(T, n, allT=None):
    """Two-sided exact p of T by enumeration."""
    allT = _null(n) if allT is None else allT
    return min(1.0, 2 * min(np.mean(allT <= T), np.mean(allT >= T)))


def _brute_interval(r, alpha=0.05):
    """Every shift t the exact test does not reject, by brute force over the Walsh averages and the
    midpoints between them (the statistic is constant between consecutive averages): (min, max)."""
    n, allT = len(r), _null(len(r))
    W = np.sort(_walsh(r))
    cand = np.concatenate([W, (W[1:] + W[:-1]) / 2, [W[0] - 1, W[-1] + 1]])
    keep = [max(_exact_p(x, n, allT) for x in range(np.sum(W > t), np.sum(W >= t) + 1)) >= alpha for t in cand]
    acc = cand[np.array(keep)]
    # a shift beyond every average accepted: the interval reaches that infinity
    return -INF if keep[-2] else acc.min(), INF if keep[-1] else acc.max()


def test_the_procedure_by_hand_without_ties():
    b = np.array([3.0, 5.0, 2.0, 7.0, 4.0, 9.0, 6.0, 2.2])
    o = np.array([2.5, 3.0, 2.9, 3.6, 4.2, 8.0, 1.0, 1.9])
    r = np.log(b) - np.log(o)
    assert np.array_equal(outcomes.log_ratio(b, o), r) and np.array_equal(outcomes.log_ratio(o, b), -r)
    W = np.sort(_walsh(r))
    ranks = stats.rankdata(np.abs(r))
    T = ranks[r > 0].sum()
    assert T == np.sum(W > 0)                                   # Tukey's identity
    est, lo, hi, p = signed_rank.shift(r)
    assert est == pytest.approx(np.median(W), rel=1e-14)
    assert p == pytest.approx(_exact_p(T, 8), rel=1e-12)
    # 8 pairs: the exact test's interval, which the normal approximation's would not be (it keeps one more
    # Walsh average on each side at alpha 0.05)
    blo, bhi = _brute_interval(r)
    assert lo == pytest.approx(blo, rel=1e-14) and hi == pytest.approx(bhi, rel=1e-14)
    # as percents
    row = paired_improvement(b, o)
    assert row["effect"] == pytest.approx(100 * (1 - math.exp(-est)), rel=1e-13)
    assert row["lo"] == pytest.approx(100 * (1 - math.exp(-lo)), rel=1e-13) and row["p"] == p


@pytest.mark.parametrize("n, alpha", [(5, 0.05), (6, 0.05), (8, 0.01), (12, 0.05), (12, 0.01), (5, 0.0625)])
def test_the_interval_is_the_exact_tests_inversion_at_small_n(n, alpha):
    """Where the exact and the normal null disagree on the critical T (these n, these alpha), the interval
    is the exact test's, as its p is; at alpha = 2 / 2^5, which five pairs' p can equal, a p of exactly
    alpha is no rejection, and its shift stays in the interval."""
    rng = np.random.default_rng(n)
    for k in range(3):
        r = rng.normal(0.3, 1.0, n) if k else np.abs(rng.normal(0.3, 1.0, n))     # all positive: T = M
        lo, hi = signed_rank.shift(r, alpha)[1:3]
        blo, bhi = _brute_interval(r, alpha)
        assert lo == pytest.approx(blo, rel=1e-13) and hi == pytest.approx(bhi, rel=1e-13), (n, alpha)
        p = signed_rank.test(r)[0]
        assert (lo > 0 or hi < 0) == (p < alpha)


# eight pairs: five finished (two of them each other's mirror: 4 -> 5 and 5 -> 4), one where only the base
# diverged, one where only the other did, one where both did
BASE = np.array([2.0, 4.0, 5.0, 10.0, 8.0, INF, 3.0, INF])
OTHER = np.array([1.0, 5.0, 4.0, 6.0, 9.0, 2.0, INF, INF])


def test_the_procedure_by_hand_with_divergences_and_ties():
    r = outcomes.log_ratio(BASE, OTHER)
    fin = np.log(BASE[:5]) - np.log(OTHER[:5])
    assert np.array_equal(r[:5], fin) and list(r[5:]) == [INF, -INF, 0.0]
    # the 36 Walsh sums of the lifted values, counted by hand: positive, the diagonal's 4 (2, 1.25, 10/6 and
    # +inf), 11 among the finite values and the tie, +inf with those 6; zero, the tie with itself, the mirror
    # pair (log 0.8 + log 1.25) and +inf with -inf; negative, the other 12
    x = outcomes.lift(r)
    S = np.array([x[i] + x[j] for i in range(8) for j in range(i, 8)])
    gt, ge = int(np.sum(S > 0)), int(np.sum(S >= 0))
    assert (gt, ge) == (4 + 11 + 6, 4 + 11 + 6 + 3) and len(S) == 36
    # no two r equal (the divergences differ in sign, one tie): the exact null of 8 pairs; T may be
    # anything from 21 to 24 as the ties break, and the centre 18 lies below: p is taken at 21
    est, lo, hi, p = signed_rank.shift(r)
    assert p == pytest.approx(_exact_p(21, 8), rel=1e-12)
    assert p == pytest.approx(max(_exact_p(t, 8) for t in range(gt, ge + 1)), rel=1e-12)
    # the estimate: the median of the 36 averages, the 18th and 19th sorted (both finite here)
    Ss = np.sort(S)
    assert est == pytest.approx((Ss[17] + Ss[18]) / 4, rel=1e-14)
    # at 95 % the interval reaches both infinities (k = M - T_b, T_b the largest T with p >= 0.05)
    Tb = max(t for t in range(18, 37) if _exact_p(t, 8) >= 0.05)
    k = 36 - Tb
    assert k == 4 and lo == outcomes.drop(Ss[k - 1] / 2) == -INF and hi == INF
    row = paired_improvement(BASE, OTHER)
    assert row["n"] == 8 and row["failures"] == 3 and row["share"] == 4 / 8 and row["hi"] == 100.0
    assert row["surv_n"] == 5 and row["surv_p"] == signed_rank.shift(fin)[3]


def test_swapping_the_arms_negates_the_estimate_and_keeps_p():
    rng = np.random.default_rng(5)
    b, o = rng.lognormal(0, 0.3, 40), rng.lognormal(0.1, 0.3, 40)
    b[3], o[7] = INF, INF
    e1, lo1, hi1, p1 = signed_rank.shift(outcomes.log_ratio(b, o))
    e2, lo2, hi2, p2 = signed_rank.shift(outcomes.log_ratio(o, b))
    assert e1 == -e2 and lo1 == -hi2 and hi1 == -lo2 and p1 == p2


def test_the_test_is_scipys_signed_rank_where_nothing_ties():
    rng = np.random.default_rng(7)
    for n in (5, 12, 30, 50, 51, 90, 200):
        r = rng.normal(0.2, 1.0, n)
        want = stats.wilcoxon(r, method="exact" if n <= 50 else "asymptotic").pvalue
        assert signed_rank.test(r)[0] == pytest.approx(want, rel=1e-12), n
    # ties without zeros or mirrored values: the normal approximation with scipy's tie correction
    r = np.array([0.1, 0.1, 0.2, 0.3, 0.3, 0.3, 0.5, -0.4, 0.6, 0.7, -0.8, 0.9])
    assert signed_rank.test(r)[0] == pytest.approx(stats.wilcoxon(r, method="asymptotic").pvalue, rel=1e-12)


def _samples(count, seed):
    """Random paired samples of every kind the reports meet: normal, rounded (ties, zeros, mirrored values),
    divergences on either side and both, all three at once."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        n = int(rng.integers(2, 130))
        kind = i % 4
        if kind == 0:
            r = rng.normal(rng.normal(0, 0.3), 1.0, n)
        elif kind == 1:
            r = np.round(rng.normal(0.2, 1.0, n), 1)
        elif kind == 2:
            r = rng.choice([-INF, 0.0, INF, 0.1, -0.1, 0.3], size=n)
        else:
            r = rng.normal(0.1, 0.5, n)
            u = rng.random(n)
            r[u < 0.15], r[u > 0.9], r[(u > 0.5) & (u < 0.6)] = INF, -INF, 0.0
        yield r


@pytest.mark.parametrize("alpha", [0.05, 0.01])
def test_the_interval_excludes_zero_exactly_when_p_is_below_alpha(alpha):
    for r in _samples(200, seed=int(1000 * alpha)):
        est, lo, hi, p = signed_rank.shift(r, alpha)
        assert lo <= est <= hi
        if math.isnan(p):                        # every pair ties: no test, and 0 is the whole interval
            assert lo == hi == 0.0
            continue
        assert (lo > 0 or hi < 0) == (p < alpha), (r, est, lo, hi, p)
        # on the percent scale the reports print too
        plo, phi = signed_rank.percent(lo), signed_rank.percent(hi)
        assert (plo > 0 or phi < 0) == (p < alpha)


def _main_job():
    df = pd.read_csv(DATA / "paper_table1.csv")
    assert len(df) == 900 and json.loads((DATA / "provenance.json").read_text())["numerics_version"] >= 4
    return df


@pytest.fixture(scope="module")
def main_tables():
    """report paper's tables of the main job's pairs, once for this module (each is seconds of power plans)."""
    return paper.tables(_main_job())


def test_on_the_main_jobs_pairs_every_interval_excludes_zero_exactly_when_p_is_below_alpha(main_tables):
    _, prs, verdicts, nulls = main_tables
    assert len(prs) == 24 and len(nulls) == 16 and len(verdicts) == 3
    for r in prs + nulls:
        for p, lo, hi in ((r["p"], r["lo"], r["hi"]), (r["surv_p"], r["surv_lo"], r["surv_hi"])):
            if not math.isnan(p):
                assert (lo > 0 or hi < 0) == (p < 0.05), (r["label"], r["metric"], p, lo, hi)


def test_holm_runs_within_each_declared_family_by_hand(main_tables):
    _, prs, _, nulls = main_tables
    for fam in paper.FAMILIES:
        rows = [r for r in prs + nulls if r["family"] == fam]
        ps = [r["p"] for r in rows]
        comps = {}
        for r in rows:                 # McNemar: once per comparison, in the family of its comparison
            if r["mcnemar_family"] == fam:
                comps[(r["base"], r["variant"])] = r["mcnemar_p"]
        allp = [p for p in ps + list(comps.values()) if not math.isnan(p)]
        m = len(allp)
        assert all(r["family_size"] == m for r in rows)
        for r in rows:
            # Holm's step-down, written out: sorted ascending, the running max of (m - j) p_(j)
            s = sorted(allp)
            adj = dict()
            run = 0.0
            for j, q in enumerate(s):
                run = max(run, min(1.0, (m - j) * q))
                adj.setdefault(q, run)
            assert r["p_holm"] == pytest.approx(adj[r["p"]], rel=1e-15), (fam, r["label"], r["metric"])
    sizes = {r["family"]: r["family_size"] for r in prs + nulls}
    # the headline: three metrics and McNemar; generalisation: offtraj of 6 rows; ablation: 5 rows x 3 + McNemar
    assert sizes["headline"] <= 4 and sizes["generalisation"] == 6 and sizes["ablation"] <= 20
    heads = [r for r in prs if r["family"] == "headline"]
    assert {r["metric"] for r in heads} == {"e_rms", "ferr_rms", "u_paper"} and {r["variant"] for r in heads} == {"dropout"}


def test_a_row_added_to_the_table_moves_no_adjusted_p_outside_its_family(monkeypatch, main_tables):
    df = _main_job()
    _, before, _, nb = main_tables
    # a new ablation row: another variant's runs under a new name
    extra = df[df["variant"] == "period_0.2"].assign(variant="period_0.2_again")
    extra = extra.assign(e_rms=extra["e_rms"] * 0.9)
    monkeypatch.setattr(paper, "ROWS", paper.ROWS + [("period_0.2_again", "again")])
    _, after, _, na = paper.tables(pd.concat([df, extra]))
    key = {(r["variant"], r["metric"]): r for r in after}
    moved = set()
    for r in before:
        a = key[(r["variant"], r["metric"])]
        if a["p_holm"] != r["p_holm"]:
            moved.add(r["family"])
    assert moved <= {"ablation", "generalisation"} and "ablation" in moved
    assert [r["p_holm"] for r in nb] == [r["p_holm"] for r in na]
    for r in before:
        if r["family"] == "headline":
            assert key[(r["variant"], r["metric"])]["p_holm"] == r["p_holm"]


def test_paired_table_takes_each_tests_family_from_the_callers_declaration():
    rng = np.random.default_rng(0)

    def side(x):
        return pd.DataFrame({"seed": range(len(x)), "e_rms": x, "ferr_rms": x * 2, "status": "ok"}).set_index("seed")
    b = side(rng.lognormal(0, 0.3, 30))
    o1, o2 = side(b["e_rms"].to_numpy() * rng.lognormal(-0.1, 0.2, 30)), side(rng.lognormal(0, 0.3, 30))
    fam = {"e_rms": "A", "ferr_rms": "B", None: "A"}
    rows = paired_table([({"c": 1}, b, o1), ({"c": 2}, b, o2)], ["e_rms", "ferr_rms"], family=lambda _, m: fam[m])
    for f in ("A", "B"):
        mine = [r for r in rows if r["family"] == f]
        got = holm([r["p"] for r in mine])     # no divergence: McNemar is no test, so a family is its rows
        assert [r["p_holm"] for r in mine] == list(got)
        assert all(r["family_size"] == 2 for r in mine)


def _noether_n(delta, alpha, power_=0.8):
    """Noether's (1987) sample size for the two-sided signed-rank test of a normal shift delta (in sd):
    (z_{1-alpha/2} + z_power)^2 / (3 (p' - 1/2)^2), p' = P(X + X' > 0) = Phi(sqrt(2) delta)."""
    pp = stats.norm.cdf(math.sqrt(2) * delta)
    return (stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power_)) ** 2 / (3 * (pp - 0.5) ** 2)


@pytest.mark.parametrize("family_size", [1, 3])
def test_power_on_normal_pairs_is_the_analytic_sample_size_at_the_corrected_level(family_size):
    rng = np.random.default_rng(11)
    sd = 0.2
    r = rng.normal(0.0, sd, 1000)
    effect = 5.0                                   # percent: a log ratio of -log(0.95) = 0.0513, 0.26 sd
    level = power.corrected(0.05, family_size)
    assert level == 0.05 / family_size
    need = power.seeds_needed(r, np.zeros(len(r), bool), effect, level)
    pop = power.shifted(r, np.zeros(len(r), bool), power.log_effect(effect))
    want = _noether_n(np.mean(pop) / np.std(pop), level)
    assert abs(need - want) <= 0.1 * want, (need, want)
    # the uncorrected level needs fewer seeds, as much fewer as the formula says
    if family_size > 1:
        plain = power.seeds_needed(r, np.zeros(len(r), bool), effect, 0.05)
        assert plain < need and abs(plain - _noether_n(np.mean(pop) / np.std(pop), 0.05)) <= 0.1 * plain


def test_power_tests_each_resampled_study_by_the_reports_own_test():
    rng = np.random.default_rng(3)
    pop = np.concatenate([rng.normal(0.05, 0.2, 90), [INF] * 5, [-INF] * 3, [0.0] * 2])
    idx = np.random.default_rng(power.SEED).integers(0, len(pop), size=(power.RESAMPLES, 40))
    p, side = signed_rank.test(pop[idx])
    for i in range(0, power.RESAMPLES, 97):
        est, lo, hi, q = signed_rank.shift(pop[idx[i]])       # what a report computes of the same pairs
        assert q == p[i]
        assert (lo > 0) == (side[i] > 0 and p[i] < 0.05) and (hi < 0) == (side[i] < 0 and p[i] < 0.05)
    assert power.power_at(pop, 40, 0.05, 1.0) == np.mean((p < 0.05) & (side > 0))
    # and a report's row is that function of the pairs' log ratios
    b, o = rng.lognormal(0, 0.2, 30), rng.lognormal(0.05, 0.2, 30)
    assert paired_improvement(b, o)["p"] == signed_rank.test(outcomes.log_ratio(b, o))[0]


def test_power_keeps_divergences_fixed_and_refuses_an_impossible_shift():
    r = np.array([0.1, 0.2, 0.3, -INF, -INF, -INF, -INF])
    fixed = np.isinf(r)
    assert power.shifted(r, fixed, 0.05) is None      # four of seven pairs at -inf hold the shift there
    pop = power.shifted(r[:4], fixed[:4], 0.5)         # one of four: 4 of the 10 averages, the shift can move
    assert signed_rank.hodges_lehmann(outcomes.lift(pop)) == pytest.approx(0.5) and pop[3] == -INF
    assert power.seeds_needed(r, fixed, 5.0) is None


def test_power_counts_only_detections_of_the_effects_sign():
    rng = np.random.default_rng(2)
    pop = power.shifted(rng.normal(0.0, 0.1, 2000), np.zeros(2000, bool), 0.1)
    assert power.power_at(pop, 30, 0.05, 0.1) > 0.9
    # the same population read as a degradation: a significant test of an improvement is no detection of it
    assert power.power_at(pop, 30, 0.05, -0.1) < 0.01


def test_the_effect_reads_minus_inf_exactly_where_half_the_walsh_averages_are_losses():
    """docs/metrics.md: with k of n pairs lost to the other arm's divergence (and none to the base's), the
    effect is -inf exactly where the k (k + 1) / 2 + k (n - k) averages that hold a loss are at least half
    of the M = n (n + 1) / 2: from about 29 % of the pairs (1 - 1/sqrt(2), the estimate's breakdown)."""
    for n in (10, 11, 40, 100):
        M = n * (n + 1) / 2
        k = next(k for k in range(n + 1) if k * (k + 1) / 2 + k * (n - k) >= M / 2)
        for lost, want in ((k, -INF), (k - 1, None)):
            r = np.concatenate([np.full(lost, -INF), np.linspace(0.1, 0.5, n - lost)])
            est = signed_rank.shift(r)[0]
            assert (est == -INF) if want else math.isfinite(est), (n, lost, est)
    assert abs(k / n - (1 - 1 / math.sqrt(2))) < 0.01          # n = 100
