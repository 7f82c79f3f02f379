"""Run against run (diff, plot) and study against study (compare), from the store alone."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from lbexp.cli import app
from lbexp.report.stats import paired_improvement
from lbexp.store import Store

R = CliRunner()
TINY = ["horizon=0.05", "solver.dt=1e-3", "metrics.transient_end=0.02", "offtraj.points=10"]
DROP = ["dropout.period=0.01", "dropout.until=0.03", "gains.gamma_switch=[0.02]"]


def invoke(*args):
    return R.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    s = tmp_path_factory.mktemp("c") / "runs"
    for args in (["variant=dnn"], ["variant=dropout", *DROP]):
        r = invoke("run", "-m", *TINY, *args, "seed=range(0,4)", "--study", "t", "--store", s, "-q")
        assert r.exit_code == 0, r.output
    r = invoke("run", "-m", *TINY, "variant=dropout", *DROP, "dropout.keep=3", "seed=range(0,4)", "--study", "k",
               "--store", s, "-q")
    assert r.exit_code == 0, r.output
    return s


def _ids(store, where):
    runs = Store(store).runs()
    return list(runs.query(where).sort_values("seed")["run_id"])


def test_diff_shows_only_what_differs(store, tmp_path):
    a, b = _ids(store, "study == 'k'")[0], _ids(store, "study == 't' and variant == 'dropout'")[0]
    r = invoke("diff", a[:8], b[:8], "--store", store, "--out", tmp_path)
    assert r.exit_code == 0, r.output
    config = r.output.split("config (only what differs):")[1].split("metric")[0]
    assert "dropout.keep" in config and config.count("\n") == 3, config       # keep alone differs
    assert "e_rms" in r.output and "trajectories first differ" in r.output
    for ext in ("png", "pdf", "csv"):
        assert (tmp_path / f"diff_{a[:8]}_{b[:8]}.{ext}").stat().st_size > 0
    csv = pd.read_csv(tmp_path / f"diff_{a[:8]}_{b[:8]}.csv")
    tr = Store(store).trajectory(a)
    e = np.linalg.norm(tr[["e1", "e2", "e3"]].to_numpy(), axis=1)
    assert np.array_equal(csv["A:e"].to_numpy(), e) and np.array_equal(csv["t"].to_numpy(), tr["t"].to_numpy())
    same = invoke("diff", a, a, "--store", store, "--out", tmp_path)
    assert "  (none)" in same.output and "trajectories identical" in same.output, same.output


def test_plot_overlays_runs(store, tmp_path):
    ids = _ids(store, "study == 't' and variant == 'dnn'")
    r = invoke("plot", *ids[:3], "--store", store, "--out", tmp_path)
    assert r.exit_code == 0 and r.output.count("wrote") == 5, r.output         # norms png, pdf, csv; layers png, pdf
    csv = pd.read_csv(next(tmp_path.glob("plot_*.csv")))
    assert {f"{i[:8]}:theta_norm" for i in ids[:3]} <= set(csv.columns)


def test_compare_pairs_by_seed_with_the_report_statistics(store):
    r = invoke("compare", "--study", "t", "--study", "k", "--where-a", "variant=dropout", "--store", store,
               "--format", "json")
    assert r.exit_code == 0, r.output
    rows = {row["metric"]: row for row in json.loads(r.output)}
    runs = Store(store).runs()
    a = runs.query("study == 't' and variant == 'dropout'").sort_values("seed")
    b = runs.query("study == 'k'").sort_values("seed")
    want = paired_improvement(a["e_rms"].to_numpy(), b["e_rms"].to_numpy())
    assert rows["e_rms"]["effect"] == want["effect"] and rows["e_rms"]["n"] == 4
    assert rows["e_rms"]["p_holm"] >= rows["e_rms"]["p"] and {r["family"] for r in rows.values()} == {"all"}
    table = invoke("compare", "--study", "t", "--study", "k", "--where-a", "variant=dropout", "--store", store)
    assert table.exit_code == 0 and "p (Holm)" in table.output, table.output


@pytest.mark.parametrize("args, words", [
    (["--study", "t", "--study", "k"], ["study 't' has 2 runs", "differ in"]),                 # dnn and dropout
    (["--study", "t", "--study", "k", "--where-a", "variant=dropout", "--where-b", "seed<2"], ["no partner"]),
    (["--study", "t"], ["--study: needs exactly two"]),
    (["--study", "t", "--study", "nope", "--where-a", "variant=dropout"], ["no runs in study 'nope'"]),
    (["--study", "t", "--study", "k", "--pair-by", "nokey"], ["--pair-by: unknown key 'nokey'"]),
    (["--study", "t", "--study", "k", "--metric", "nometric"], ["--metric: unknown metric"]),
])
def test_a_bad_comparison_is_one_line(store, args, words):
    r = invoke("compare", *args, "--store", store)
    assert r.exit_code == 2 and r.output.startswith("error: ") and r.output.count("\n") == 1, r.output
    assert all(w in r.output for w in words), r.output


@pytest.mark.parametrize("cmd", [["diff", "aaaa", "bbbb"], ["plot", "aaaa"], ["compare", "--study", "a", "--study", "b"]])
def test_new_commands_on_a_missing_or_unknown_store(tmp_path, cmd, store):
    r = invoke(*cmd, "--store", tmp_path / "nostore")
    assert r.exit_code == 2 and "--store" in r.output and r.output.count("\n") == 1, r.output
    if cmd[0] != "compare":
        r = invoke(*cmd, "--store", store)
        assert r.exit_code == 2 and "run_id: no run match" in r.output, r.output


def test_new_commands_on_a_corrupt_store(store, tmp_path):
    import shutil
    bad = tmp_path / "runs"
    shutil.copytree(store, bad)
    part = sorted((bad / "summary").glob("part-*.parquet"))[0]
    part.write_bytes(b"not parquet")
    rid = Store(store).runs()["run_id"][0]
    for cmd in (["query", "select count(*) from runs"], ["diff", rid, rid], ["plot", rid],
                ["compare", "--study", "t", "--study", "k"]):
        r = invoke(*cmd, "--store", bad)
        assert r.exit_code == 2 and r.output.startswith("error: ") and r.output.count("\n") == 1, (cmd, r.output)


def test_diff_names_a_changed_input_file_by_its_digest_once(tmp_path):
    from lbexp.core import network
    sizes = network.layer_sizes(3, 3, 7, 10, True)
    store = tmp_path / "runs"
    for scale in (0.3, 0.5):
        f = tmp_path / f"w{scale}.npz"
        rng = np.random.default_rng(0)
        np.savez(f, **{f"V{j}": rng.normal(0, scale, (sizes[j], sizes[j + 1])) for j in range(8)})
        assert invoke("run", *TINY, *DROP, f"network.init_file={f}", "--store", store).exit_code == 0
    a, b = Store(store).summary()["run_id"]
    r = invoke("diff", a, b, "--store", store, "--out", tmp_path / "d")
    config = r.output.split("config (only what differs):")[1].split("metric")[0]
    assert config.count("digest.init_file") == 1 and "digests." not in config, config


def test_a_metric_named_twice_is_tested_once(store):
    # issue 24: --metric e_rms twice doubled the Holm correction
    pick = ["--study", "t", "--study", "k", "--where-a", "variant=dropout", "--store", store, "--format", "csv"]
    once = invoke("compare", *pick, "--metric", "e_rms", "--metric", "ferr_rms")
    twice = invoke("compare", *pick, "--metric", "e_rms", "--metric", "ferr_rms", "--metric", "e_rms")
    assert once.exit_code == 0 and twice.exit_code == 0, twice.output
    assert once.output == twice.output and once.output.count("e_rms") == 1


def test_a_study_against_itself_is_refused(store):
    # issue 24: it exited 0 with 0 % everywhere
    r = invoke("compare", "--study", "t", "--study", "t", "--store", store)
    assert r.exit_code == 2 and r.output.startswith("error: --study: compares study 't' with itself"), r.output
    ok = invoke("compare", "--study", "t", "--study", "t", "--where-a", "variant=dnn", "--where-b", "variant=dropout",
                "--store", store)
    assert ok.exit_code == 0, ok.output


def _holm_by_definition(ps):
    """Holm (1979): with p_(1) <= .. <= p_(m), the adjusted p_(i) = min(1, max_{j <= i} (m - j + 1) p_(j))."""
    m = len(ps)
    order = sorted(range(m), key=lambda i: ps[i])
    out = [0.0] * m
    for pos, i in enumerate(order):
        out[i] = min(1.0, max((m - j) * ps[order[j]] for j in range(pos + 1)))
    return out


def test_compare_family_declares_which_tests_holm_corrects_together(store):
    from lbexp.report.stats import holm
    base = ["compare", "--study", "t", "--study", "k", "--where-a", "variant=dropout", "--store", store,
            "--metric", "e_rms", "--metric", "ferr_rms", "--metric", "u_paper"]
    r = invoke(*base, "--family", "e_rms,ferr_rms", "--format", "json")
    assert r.exit_code == 0, r.output
    rows = {row["metric"]: row for row in json.loads(r.output)}
    assert rows["e_rms"]["family"] == rows["ferr_rms"]["family"] == "e_rms,ferr_rms" and rows["u_paper"]["family"] == "rest"
    assert [rows[m]["p_holm"] for m in ("e_rms", "ferr_rms")] == list(holm([rows["e_rms"]["p"], rows["ferr_rms"]["p"]]))
    # the rest: u_paper and McNemar (no divergence here, so no test): u_paper's p is its own
    assert rows["u_paper"]["p_holm"] == rows["u_paper"]["p"] and rows["u_paper"]["family_size"] == 1
    for args in (["--family", "e_rms", "--family", "e_rms,u_paper"], ["--family", "offtraj_rms"], ["--family", ","]):
        bad = invoke(*base, *args)
        assert bad.exit_code == 2 and bad.output.startswith("error: --family") and bad.output.count("\n") == 1, bad.output
    both = invoke(*base, "--family", "e_rms,divergence", "--format", "json")
    assert both.exit_code == 0 and json.loads(both.output)[0]["mcnemar_family"] == "e_rms,divergence", both.output


def test_compare_pairs_by_seed_whatever_the_stored_order(store):
    # issue 24: pairing by row position passed while both sides were stored in seed order
    from scipy import stats as st

    from lbexp.report import stats
    r = invoke("run", "-m", *TINY, "variant=dropout", *DROP, "dropout.keep=4", "seed=3,0,2,1", "runner.executor=serial",
               "--study", "o", "--store", store, "-q")
    assert r.exit_code == 0, r.output
    runs = Store(store).runs()
    assert list(runs[runs["study"] == "o"]["seed"]) == [3, 0, 2, 1]           # stored out of seed order
    metrics = ["e_rms", "ferr_rms", "u_paper"]
    r = invoke("compare", "--study", "t", "--study", "o", "--where-a", "variant=dropout", "--store", store,
               "--format", "json", *[a for m in metrics for a in ("--metric", m)])
    assert r.exit_code == 0, r.output
    rows = {row["metric"]: row for row in json.loads(r.output)}
    a = runs.query("study == 't' and variant == 'dropout'").sort_values("seed")
    b = runs.query("study == 'o'").sort_values("seed")
    assert list(a["seed"]) == list(b["seed"]) == [0, 1, 2, 3]
    ps = []
    for m in metrics:
        x, y = a[m].to_numpy(), b[m].to_numpy()
        r = np.log(x) - np.log(y)
        walsh = np.sort([(r[i] + r[j]) / 2 for i in range(4) for j in range(i, 4)])
        row = rows[m]
        assert row["n"] == 4 and row["effect"] == pytest.approx(100 * (1 - math.exp(-np.median(walsh))), rel=1e-12), m
        # four pairs: no two-sided p reaches 0.05 (the smallest is 2 / 16), so the interval is the whole line
        assert row["lo"] == -math.inf and row["hi"] == 100.0, m
        assert row["p"] == pytest.approx(st.wilcoxon(r).pvalue, rel=1e-12) and row["share"] == float(np.mean(r > 0)), m
        ps.append(row["p"])
    assert stats.BOOT_SEED == 0
    for m, want in zip(metrics, _holm_by_definition(ps)):
        assert rows[m]["p_holm"] == pytest.approx(want, rel=1e-15, abs=0), m


def test_holm_against_its_definition():
    from lbexp.report.stats import holm
    rng = np.random.default_rng(1)
    for m in (1, 2, 3, 5, 8):
        for _ in range(50):
            ps = list(rng.uniform(0, 0.3, m) ** 2)
            assert np.allclose(holm(ps), _holm_by_definition(ps), rtol=1e-15, atol=0)
    # the running maximum: an adjusted value never falls below a smaller p's
    assert list(holm([0.01, 0.011, 0.04])) == pytest.approx([0.03, 0.03, 0.04])
    adj = holm([0.2, float("nan"), 0.01])                  # a NaN (no test) is left out of m
    assert adj[2] == pytest.approx(0.02) and adj[0] == pytest.approx(0.2) and np.isnan(adj[1])


def test_paired_table_intersects_unequal_seed_sets():
    # report paper pairs what both sides have (documented in stats.paired_table); compare refuses instead
    from lbexp.report.stats import paired_improvement, paired_table
    base = pd.DataFrame({"seed": [4, 0, 1, 2, 3], "e_rms": [5.0, 1.0, 2.0, 3.0, 4.0], "status": "ok"}).set_index("seed")
    other = pd.DataFrame({"seed": [6, 2, 3, 4, 5], "e_rms": [1.0, 2.5, 3.0, 3.5, 0.1], "status": "ok"}).set_index("seed")
    (row,) = paired_table([({}, base, other)], ["e_rms"])
    want = paired_improvement(np.array([3.0, 4.0, 5.0]), np.array([2.5, 3.0, 3.5]))
    assert row["n"] == 3 and row["effect"] == want["effect"] and row["lo"] == want["lo"] and row["p"] == want["p"]


def test_compare_names_the_conditions_of_a_split_study(store):
    r = invoke("compare", "--study", "t", "--study", "t", "--where-a", "variant=dnn", "--where-b", "variant=dropout",
               "--store", store)
    assert r.exit_code == 0, r.output
    assert "'t [variant=dropout]' over 't [variant=dnn]'" in r.output and "4 pairs, 0 with a failure" in r.output


def test_power_from_a_studys_pairs(store):
    r = invoke("power", "--study", "t", "--where-a", "variant=dnn", "--where-b", "variant=dropout", "--metric", "e_rms",
               "--effect", "20", "--store", store)
    assert r.exit_code == 0, r.output
    assert "4 pairs, 0 with a failure" in r.output and "seeds needed to detect 20 %" in r.output, r.output
    # four seeds cannot reach p < 0.05 two-sided: no effect is detectable at the study's own N
    assert "smallest improvement these 4 seeds detect with 0.8 power at alpha 0.05: none up to 99.9 %" in r.output, \
        r.output
    # a family of three: each test at 0.05 / 3, and more seeds for the same effect
    fam = invoke("power", "--study", "t", "--where-a", "variant=dnn", "--where-b", "variant=dropout", "--metric",
                 "e_rms", "--effect", "20", "--family-size", "3", "--store", store)
    assert fam.exit_code == 0 and "alpha 0.05 over 3 tests (one test at 0.0167)" in fam.output, fam.output
    need = [int(x.rsplit(": ", 1)[1]) for x in (r.output, fam.output) for x in x.splitlines()
            if x.startswith("seeds needed") and x.rsplit(": ", 1)[1].isdigit()]
    assert len(need) == 2 and need[1] > need[0], (r.output, fam.output)


@pytest.mark.parametrize("args, key", [
    (["--effect", "0"], "--effect"), (["--effect", "nan"], "--effect"), (["--effect", "101"], "--effect"),
    (["--effect", "100"], "--effect"), (["--family-size", "0"], "--family-size"),
    (["--power", "1"], "--power"), (["--alpha", "0"], "--alpha"), (["--metric", "nometric"], "--metric"),
    (["--where-b", "seed<2"], "--pair-by"),
])
def test_a_bad_power_question_is_one_line(store, args, key):
    before = sorted(p.name for p in Path(store).rglob("*"))
    r = invoke("power", "--study", "t", "--where-a", "variant=dnn", "--where-b", "variant=dropout", *args,
               "--store", store)
    assert r.exit_code == 2 and r.output.startswith(f"error: {key}") and r.output.count("\n") == 1, r.output
    assert sorted(p.name for p in Path(store).rglob("*")) == before


def test_report_factorial_without_its_runs_is_one_line(store, tmp_path):
    r = invoke("report", "factorial", "--store", store, "--out", tmp_path / "f")
    assert r.exit_code == 2 and "authors_factorial" in r.output and r.output.count("\n") == 1, r.output
    assert not (tmp_path / "f").exists()
