"""The attribution ladder: its rungs are one change apart and end at lbexp's defaults, and its
report's statistics are the definitions (recomputed here with scipy, on seed-sorted arrays)."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats
from typer.testing import CliRunner

from lbexp.api import compose
from lbexp.cli import app
from lbexp.record.columns import flatten_stored
from lbexp.record.identity import physics, run_id
from lbexp.report import ladder, outcomes, signed_rank

RUNGS = ladder.rungs()
ROOT = Path(__file__).resolve().parents[1]


def compose_sweep_variants(experiment):
    """The variants an experiment file sweeps, in order."""
    spec = yaml.safe_load((ROOT / "conf" / "experiment" / f"{experiment}.yaml").read_text())
    return spec["hydra"]["sweeper"]["params"]["variant"].split(",")


def _flat(variant):
    return flatten_stored(physics(compose([f"variant={variant}"])))


def test_each_rung_changes_what_it_says_and_only_that():
    # what each rung may change, by config key (ladder.RUNGS says it in words)
    allowed = {1: {"deviation.xd5_dot"}, 2: {"deviation.dphi_point"}, 3: {"dropout.policy"}, 4: {"gains.gamma"},
               5: {"solver.method", "solver.dt"}, 6: {"gains.ke", "gains.ks"}, 7: {"dropout.period", "dropout.keep"},
               8: {"plant.name", "network.depth", "network.bias", "network.init"},
               9: {"solver.dt"}, 10: {"projection.kind", "projection.margin"},
               11: {"gains.gamma", "gains.gamma_switch"}}
    dropout_only = {3, 4, 7, 11}
    assert [n for n, _ in RUNGS] == list(range(12))
    # the report's captions are the variants' registry: each rung has its two variant files, the
    # experiment sweeps them all, and no ladder variant is without a caption
    files = {p.stem for p in (ROOT / "conf" / "variant").glob("ladder_r*.yaml")}
    assert files == {ladder.variant(n, arm) for n, _ in RUNGS for arm in ladder.ARMS}
    swept = compose_sweep_variants("authors_ladder")
    assert swept == [ladder.variant(n, arm) for n, _ in RUNGS for arm in ladder.ARMS]
    for arm in ladder.ARMS:
        prev = _flat(ladder.variant(0, arm))
        assert prev == _flat(f"authors_{arm}")
        for n, _ in RUNGS[1:]:
            cur = _flat(ladder.variant(n, arm))
            changed = {k for k in set(prev) | set(cur) if prev.get(k) != cur.get(k)}
            assert changed == (set() if arm == "dnn" and n in dropout_only else allowed[n]), (arm, n, changed)
            prev = cur


def test_rung_10_is_lbexps_defaults_with_the_same_run_ids():
    for arm in ladder.ARMS:
        assert run_id(compose([f"variant={ladder.variant(10, arm)}"])) == run_id(compose([f"variant={arm}"]))


def _synthetic(seeds, rng, missing=()):
    rows = []
    for n, _ in RUNGS:
        for arm in ladder.ARMS:
            for s in seeds:
                status = "diverged" if (n, arm, s) in missing else "ok"
                rows.append({"variant": ladder.variant(n, arm), "seed": s, "status": status,
                             **{m: float(rng.lognormal(0, 0.5)) for m in ("e_rms", "ferr_rms", "u_paper", "u_rms")}})
    return pd.DataFrame(rows).sample(frac=1.0, random_state=3).reset_index(drop=True)     # any row order


def _holm(ps):
    # Holm's definition, written out: the i-th smallest p times (m - i + 1), made monotone, capped at 1
    order = np.argsort(ps)
    m, adj, out = len(ps), 0.0, np.empty(len(ps))
    for i, j in enumerate(order):
        adj = max(adj, (m - i) * ps[j])
        out[j] = min(1.0, adj)
    return out


def _by_hand(x, dx, y, dy):
    """The outcome rules written out pair by pair (docs/metrics.md, "Outcomes"): the log ratio of x to y,
    +inf where only x diverged, -inf where only y did, 0 where both did."""
    out = []
    for a, da, b, db in zip(x, dx, y, dy):
        out.append(0.0 if da and db else np.inf if da else -np.inf if db else math.log(a) - math.log(b))
    return np.array(out)


def test_every_field_is_its_definition():
    rng = np.random.default_rng(5)
    seeds = [3, 0, 7, 1, 5, 2, 6, 4, 9, 8, 11, 10]
    df = _synthetic(seeds, rng, missing={(4, "dnn", 7), (4, "dropout", 2), (4, "dropout", 9), (5, "dnn", 1),
                                         (5, "dropout", 1)})
    rows, counts = ladder.tables(df, select=4)
    assert len(rows) == 3 * len(RUNGS)
    ps, mcn = [], {}
    for r in rows:
        a = df[df["variant"] == ladder.variant(r["rung"], "dnn")].set_index("seed").sort_index()
        b = df[df["variant"] == ladder.variant(r["rung"], "dropout")].set_index("seed").sort_index()
        x, y = a[r["metric"]].to_numpy(), b[r["metric"]].to_numpy()
        dx, dy = (a["status"] == "diverged").to_numpy(), (b["status"] == "diverged").to_numpy()
        # every seed is a pair, diverged or not
        assert r["n"] == 12 and r["failures"] == int(np.sum(dx | dy)) == {4: 3, 5: 1}.get(r["rung"], 0)
        lr = _by_hand(x, dx, y, dy)
        # numpy's vectorised log and libm's may differ in the last bit
        np.testing.assert_allclose(outcomes.log_ratio(np.where(dx, np.inf, x), np.where(dy, np.inf, y)), lr, rtol=1e-15)
        lr = outcomes.log_ratio(np.where(dx, np.inf, x), np.where(dy, np.inf, y))
        est, lo, hi, p = signed_rank.shift(lr)
        assert r["effect_pct"] == signed_rank.percent(est) and r["p"] == p
        if not (dx | dy).any():         # nothing diverged: the Walsh averages' median, and scipy's signed-rank test
            walsh = [(lr[i] + lr[j]) / 2 for i in range(12) for j in range(i, 12)]
            assert est == pytest.approx(np.median(walsh), rel=1e-12)
            assert p == pytest.approx(stats.wilcoxon(lr).pvalue, rel=1e-12)
        assert r["ci_low"] <= r["effect_pct"] <= r["ci_high"] and r["family_size"] == 3 * len(RUNGS) + 1
        fin = ~dx & ~dy
        assert r["surv_n"] == fin.sum() and r["surv_effect_pct"] == signed_rank.percent(signed_rank.shift(lr[fin])[0])
        wins = np.where(dx & dy, 0.5, np.where(dy, 0.0, np.where(dx, 1.0, (y < x) + 0.5 * (y == x))))
        assert r["poi"] == pytest.approx(wins.mean(), rel=1e-12)
        ps.append(r["p"])
        mcn[r["rung"]] = r["mcnemar_p"]
        # best of 4: in each block of 4 consecutive seeds, each arm's finished run of lowest e_rms^2 + 0.01 u_rms^2
        imps = []
        for b0 in (0, 4, 8):
            block = [s for s in range(b0, b0 + 4)]
            ka, kb = (side.loc[block][side.loc[block, "status"] == "ok"] for side in (a, b))
            pa = ka.loc[(ka["e_rms"] ** 2 + 0.01 * ka["u_rms"] ** 2).idxmin()]
            pb = kb.loc[(kb["e_rms"] ** 2 + 0.01 * kb["u_rms"] ** 2).idxmin()]
            imps.append(100 * (pa[r["metric"]] - pb[r["metric"]]) / pa[r["metric"]])
        assert r["select_pct"] == pytest.approx(np.median(imps), rel=1e-12)
    # McNemar on rung 4: 1 seed where only the DNN diverged, 2 where only the Dropout DNN did
    assert mcn[4] == pytest.approx(stats.binomtest(1, 3, 0.5).pvalue) and mcn[5] != mcn[5]   # 5: no discordant pair
    family = _holm(np.array(ps + [mcn[4]]))            # the one McNemar test there is joins the signed-rank tests
    assert np.allclose([r["p_holm"] for r in rows], family[:len(rows)], rtol=1e-12)
    assert {(c["rung"], c["arm"]): c["diverged"] for c in counts}[(4, "dnn")] == 1


def test_sentences_carry_each_rungs_share_of_the_claim():
    rows = [{"rung": n, "change": c, "metric": m, "effect_pct": v, "n": 12, "failures": 1}
            for n, c in RUNGS[:2] for m, v in zip(ladder.METRICS, (10.0, 20.0, 30.0) if n == 0 else (29.16, 20.0, 5.0))]
    s = ladder.sentences(rows)
    assert len(s) == 2
    # e_rms 10 -> 29.16: +19.2 points, half of the paper's 38.32 %
    assert "+19.2 points, +50 % of the claimed 38.32 %" in s[1]
    assert "-25.0 points, -50 % of the claimed 50.44 %" in s[1]
    assert all("12 pairs, 1 with a failure" in line for line in s)


def test_report_ladder_from_a_store(tmp_path):
    r = CliRunner()
    store = tmp_path / "runs"
    # the reference backend: rungs 0-7 have the authors' 25 hidden layers, whose two kernel passes
    # (with and without their slope point) take 40-80 s each to compile on an empty cache
    out = r.invoke(app, ["run", "-m", "experiment=authors_ladder", "seed=range(0,2)", "horizon=0.02", "offtraj.points=0",
                         "solver.batch=1", "solver.backend=reference", "runner.executor=serial", "--store", str(store), "-q"])
    assert out.exit_code == 0, out.output
    rep = r.invoke(app, ["report", "ladder", "--select", "2", "--store", str(store), "--out", str(tmp_path / "r")])
    assert rep.exit_code == 0, rep.output
    csv = pd.read_csv(tmp_path / "r" / "ladder.csv")
    assert list(csv.columns) == ["rung", "change", "metric", "n", "failures", "effect_pct", "ci_low", "ci_high", "p",
                                 "p_holm", "poi", "mcnemar_p", "mcnemar_holm", "family_size", "surv_n",
                                 "surv_effect_pct", "surv_p_holm", "select_pct"]
    assert len(csv) == 36 and (tmp_path / "r" / "ladder.png").stat().st_size > 0
    assert (tmp_path / "r" / "ladder.md").read_text().count("- Rung ") == 12
    bad = r.invoke(app, ["report", "ladder", "--study", "nope", "--store", str(store), "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "--study" in bad.output and not (tmp_path / "x").exists()
    bad = r.invoke(app, ["report", "ladder", "--select", "0", "--store", str(store), "--out", str(tmp_path / "y")])
    assert bad.exit_code == 2 and "--select" in bad.output and not (tmp_path / "y").exists()
    # issue 31, item 8: a block larger than the seeds (or than any number) is one line, and nothing is written
    for n in ("5", str(10 ** 26)):
        bad = r.invoke(app, ["report", "ladder", "--select", n, "--store", str(store), "--out", str(tmp_path / "z")])
        assert bad.exit_code == 2 and bad.output.startswith("error: --select: must be at most the seeds"), bad.output
        assert bad.output.count("\n") == 1 and not (tmp_path / "z").exists()


def test_best_of_n_keeps_the_run_of_lowest_comparison_cost_not_of_lowest_e_rms():
    """Comparison.m's cost is e_rms^2 + 0.01 u_rms^2: a run with the lowest e_rms but a large u_rms
    is not the one kept; a diverged run is kept only where its whole block diverged; a last partial
    block is left out."""
    def frame(rows):
        return pd.DataFrame(rows, columns=["seed", "status", "e_rms", "u_rms", "ferr_rms", "u_paper"]).set_index("seed")
    # block 0 (seeds 0, 1): the base's seed 0 has the lower e_rms (1.0 against 1.1) but cost 1 + 0.01 * 400 = 5,
    # seed 1 costs 1.21 + 0.01 * 1 = 1.22: seed 1 is kept; block 1 (2, 3): the other arm's seed 2 diverged
    base = frame([(0, "ok", 1.0, 20.0, 10.0, 100.0), (1, "ok", 1.1, 1.0, 20.0, 200.0),
                  (2, "ok", 2.0, 1.0, 30.0, 300.0), (3, "ok", 3.0, 1.0, 40.0, 400.0), (4, "ok", 0.1, 0.1, 1.0, 1.0)])
    other = frame([(0, "ok", 0.5, 1.0, 5.0, 50.0), (1, "ok", 0.9, 1.0, 9.0, 90.0),
                   (2, "diverged", 0.1, 0.1, 0.1, 0.1), (3, "ok", 1.5, 1.0, 15.0, 150.0), (4, "ok", 9.0, 9.0, 9.0, 9.0)])
    out = ladder.select_improvement(base, other, 2)
    # block 0: base keeps seed 1 (ferr 20), other keeps seed 0 (cost 0.26; ferr 5): 75 %; block 1: base keeps
    # seed 2 (ferr 30), other keeps seed 3 (ferr 15; seed 2 diverged): 50 %; seed 4 is a partial block
    assert out["ferr_rms"] == (pytest.approx(62.5), 2)
    assert out["e_rms"] == (pytest.approx(np.median([100 * (1.1 - 0.5) / 1.1, 100 * (2.0 - 1.5) / 2.0])), 2)
