"""Reports: numbers against an independent computation on a hand-built store; figures; end to end."""

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from scipy import stats
from typer.testing import CliRunner

from lbexp.cli import app
from lbexp.report.paper import ROWS, tables
from lbexp.report.stats import mean_ci, median_ci, paired_improvement
from lbexp.store import Store

R = CliRunner()


def _hand_built():
    rng = np.random.default_rng(3)
    rows = []
    for var, _ in ROWS:
        for seed in range(12):
            base = 1.0 + 0.1 * seed
            scale = 1.0 if var in ("dnn", "control") else 0.6 + 0.05 * rng.random()
            rows.append({"run_id": f"{var}-{seed}", "variant": var, "seed": seed, "study": "s",
                         "status": "diverged" if (var == "period_0.2" and seed == 0) else "ok",
                         "e_rms": base * scale, "ferr_rms": 20 * base * scale, "u_paper": 300 * base * scale,
                         "u_rms": 16 * base * scale, "offtraj_rms": 30 * base / scale})
    return pd.DataFrame(rows)


def test_a_report_reads_the_runs_in_one_order_whatever_order_they_were_stored_in():
    """Row order moves the bootstrap intervals (the store's order is the order runs finished in):
    store.current() gives the rows in one order, so two stores of the same runs report the same."""
    from lbexp.store.views import canonical
    df = _hand_built()
    shuffled = df.sample(frac=1, random_state=5)
    assert repr(tables(shuffled)) != repr(tables(df))              # the order does matter to the numbers
    assert repr(tables(canonical(shuffled))) == repr(tables(canonical(df)))
    pd.testing.assert_frame_equal(canonical(shuffled), canonical(df))


def test_table_numbers_match_an_independent_computation():
    df = _hand_built()
    rows, paired, verdicts, _ = tables(df)
    drop = df[(df.variant == "dropout")]
    r = next(r for r in rows if r["variant"] == "dropout")
    x = drop["e_rms"].to_numpy()
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    assert r["e_rms_mean"] == pytest.approx(x.mean(), rel=1e-12)
    assert r["e_rms_lo"] == pytest.approx(x.mean() - half, rel=1e-12)
    assert r["e_rms_hi"] == pytest.approx(x.mean() + half, rel=1e-12)
    assert r["e_rms_median"] == pytest.approx(np.median(x))
    d = next(r for r in rows if r["variant"] == "period_0.2")
    assert d["diverged"] == 1 and d["seeds"] == 12
    base = df[df.variant == "dnn"].sort_values("seed")["ferr_rms"].to_numpy()
    other = drop.sort_values("seed")["ferr_rms"].to_numpy()
    r = np.log(base) - np.log(other)
    walsh = [(r[i] + r[j]) / 2 for i in range(len(r)) for j in range(i, len(r))]
    p = next(p for p in paired if p["variant"] == "dropout" and p["metric"] == "ferr_rms")
    assert p["effect"] == pytest.approx(100 * (1 - math.exp(-np.median(walsh))), rel=1e-12)
    assert p["share"] == 1.0
    assert p["p"] == pytest.approx(stats.wilcoxon(base, other).pvalue)
    assert p["lo"] <= p["effect"] <= p["hi"] and p["family"] == "headline"
    v = next(v for v in verdicts if v["metric"] == "ferr_rms")
    assert v["significant"] and v["claimed"] == 53.67
    assert v["inside"] == (p["lo"] <= 53.67 <= p["hi"])
    o = next(p for p in paired if p["variant"] == "dropout" and p["metric"] == "offtraj_rms")
    assert o["effect"] < 0 and o["share"] == 0.0 and o["family"] == "generalisation"     # built worse off it
    c = next(p for p in paired if p["variant"] == "control" and p["metric"] == "e_rms")
    assert c["effect"] == 0.0 and math.isnan(c["p"]) and c["family"] == "ablation"


def test_a_diverged_run_never_enters_a_finished_runs_cell_and_each_row_is_its_variant():
    df = _hand_built()
    bad = (df.variant == "period_0.2") & (df.seed == 0)
    df.loc[bad, ["e_rms", "ferr_rms", "u_paper"]] = 1e6          # what a diverged row may hold
    rows, _, _, _ = tables(df)
    for r in rows:
        fin = df[(df.variant == r["variant"]) & (df.status == "ok")]
        assert r["e_rms_mean"] == pytest.approx(fin["e_rms"].mean(), rel=1e-12), r["variant"]
        assert r["u_paper_median"] == pytest.approx(np.median(fin["u_paper"]), rel=1e-12), r["variant"]
        assert r["seeds"] == 12
    d = next(r for r in rows if r["variant"] == "period_0.2")
    assert d["e_rms_mean"] < 10 and d["diverged"] == 1


def test_stats_edge_cases():
    m, lo, hi = mean_ci([2.0])
    assert m == 2.0 and math.isnan(lo)
    assert paired_improvement([], [])["n"] == 0
    # a NaN (offtraj with offtraj.points=0, a diverged seed) makes the median undefined: NaNs, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert all(math.isnan(v) for v in median_ci([1.0, math.nan, 2.0]))
        p = paired_improvement([1.0, math.nan, 2.0], [0.5, 1.0, 1.0])
        assert math.isnan(p["effect"]) and math.isnan(p["lo"]) and math.isnan(p["hi"])
        assert math.isnan(paired_improvement([-1.0, 1.0], [0.5, 0.5])["effect"])   # a negative metric: no ratio
        assert paired_improvement([0.0, 1.0], [0.0, 0.5])["effect"] > 0            # 0 and 0 tie


def test_report_end_to_end_and_byte_identical(tmp_path):
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", "-m", "horizon=0.3", "solver.dt=1e-3", "offtraj.points=0", "experiment=paper_table1",
                       "seed=range(0,3)", "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    outs = []
    for k in range(2):
        out = tmp_path / f"rep{k}"
        rep = R.invoke(app, ["report", "paper", "--store", str(store), "--out", str(out)])
        assert rep.exit_code == 0, rep.output
        outs.append(out)
    for name in ("table1.md", "table1.csv", "table1.tex", "paired.csv", "report.html"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes()
    _check_html(outs[0])
    # what every report reads: the same rows in the same order, stored in whatever order
    from lbexp.store import Store, views
    first, _ = Store(store).current()
    rows = views.runs
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(views, "runs", lambda st, with_failures=False: rows(st, with_failures).iloc[::-1])
        pd.testing.assert_frame_equal(Store(store).current()[0], first)
    md = (outs[0] / "table1.md").read_text()
    assert "| DNN | 3 | 0 | 1.32 |" in md and "38.32 %" in md
    for fig in ("fig2", "fig3", "fig4"):
        img = np.asarray(Image.open(outs[0] / f"{fig}.png").convert("L"), dtype=float)
        assert img.std() > 5 and (outs[0] / f"{fig}.pdf").stat().st_size > 1000
    missing = R.invoke(app, ["report", "paper", "--store", str(store), "--study", "nope"])
    assert missing.exit_code == 2 and "nope" in missing.output and "lbexp run --multirun experiment=paper_table1" \
        in missing.output and missing.output.count("\n") == 1


def test_grid_report_cells_gaps_and_errors(tmp_path):
    store = tmp_path / "runs"
    base = ["run", "-m", "horizon=0.1", "solver.dt=1e-3", "dropout.period=0.01", "dropout.until=0.05",
            "gains.gamma_switch=[0.05]", "offtraj.points=0", "seed=range(0,3)", "--study", "g", "--store", str(store), "-q"]
    assert R.invoke(app, base + ["dropout.keep=1,3", "network.width=6"]).exit_code == 0
    assert R.invoke(app, base + ["dropout.keep=5", "network.width=8"]).exit_code == 0      # (5, 6) and (1|3, 8) empty
    out = tmp_path / "grid"
    for extra in ([], ["--heatmap"]):
        r = R.invoke(app, ["report", "grid", "--study", "g", "--x", "dropout.keep", "--y", "network.width",
                           "--metric", "e_rms", "--store", str(store), "--out", str(out), *extra])
        assert r.exit_code == 0, r.output
    table = pd.read_csv(out / "g_e_rms_dropout.keep_network.width.csv")
    assert len(table) == 6
    empty = table[table["n_ok"] == 0]
    assert sorted(zip(empty["dropout.keep"], empty["network.width"])) == [(1, 8), (3, 8), (5, 6)]
    assert empty["median"].isna().all()
    df = pd.read_parquet(store / "summary")
    cell = df[(df["dropout.keep"] == 3) & (df["network.width"] == 6)]["e_rms"]
    row = table[(table["dropout.keep"] == 3) & (table["network.width"] == 6)].iloc[0]
    assert row["n_ok"] == 3 and row["median"] == pytest.approx(np.median(cell), rel=1e-5)
    assert row["lo"] <= row["median"] <= row["hi"]
    for stem in ("g_e_rms_dropout.keep_network.width", "g_e_rms_dropout.keep_network.width_heatmap"):
        img = np.asarray(Image.open(out / f"{stem}.png").convert("L"), dtype=float)
        assert img.std() > 5
    pooled = R.invoke(app, ["report", "grid", "--study", "g", "--x", "network.width", "--metric", "e_rms",
                            "--store", str(store), "--out", str(out)])          # width 6 holds keep 1 and 3
    assert pooled.exit_code == 2 and "dropout.keep also varies" in pooled.output, pooled.output
    sliced = R.invoke(app, ["report", "grid", "--study", "g", "--x", "dropout.keep", "--metric", "e_rms",
                            "--where", "network.width=6", "--store", str(store), "--out", str(out)])
    assert sliced.exit_code == 0, sliced.output
    assert len(pd.read_csv(out / "g_e_rms_dropout.keep_network.width=6.csv")) == 2
    for args, key in ((["--x", "dropout.kep", "--metric", "e_rms"], "network.width"),
                      (["--x", "dropout.keep", "--metric", "erms"], "ferr_rms"),
                      (["--x", "horizon", "--metric", "e_rms"], "swept keys")):
        r = R.invoke(app, ["report", "grid", "--study", "g", *args, "--store", str(store), "--out", str(out)])
        assert r.exit_code == 2 and key in r.output and r.output.count("\n") == 1, r.output


def test_runs_of_an_earlier_numerics_version_are_left_out(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", "-m", "horizon=0.05", "solver.dt=1e-3", "offtraj.points=0", "experiment=paper_table1",
                       "seed=range(0,2)", "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    # the same configurations as an older lbexp stored them: other run_ids, older numerics, no
    # numerics column at all in the oldest parts; members of the same study
    st = Store(store)
    t = pa.concat_tables([pq.read_table(p) for p in sorted((store / "summary").glob("part-*.parquet"))])
    lab = st.labels().set_index("run_id")

    def older(offset, study=None):
        ids = [f"{offset + i:016x}" for i in range(len(t))]
        st.add_labels([(n, study or lab.loc[o, "study"], lab.loc[o, "variant"])
                       for o, n in zip(t.column("run_id").to_pylist(), ids)])
        return t.set_column(0, "run_id", pa.array(ids))
    pq.write_table(older(0).drop(["numerics"]), store / "summary" / "part-old-a.parquet")
    old = older(1000)
    pq.write_table(old.set_column(old.schema.get_field_index("numerics"), "numerics", pa.array(["1"] * len(t))),
                   store / "summary" / "part-old-b.parquet")
    rep = R.invoke(app, ["report", "paper", "--store", str(store), "--out", str(tmp_path / "rep")])
    assert rep.exit_code == 0, rep.output
    assert f"left out {2 * len(t)} stored runs of an earlier numerics version" in rep.output
    assert "| DNN | 2 | 0 |" in (tmp_path / "rep" / "table1.md").read_text()
    grid = ["report", "grid", "--x", "variant", "--metric", "e_rms", "--store", str(store), "--out", str(tmp_path / "g")]
    rep = R.invoke(app, grid + ["--study", "paper_table1"])
    assert rep.exit_code == 0, rep.output
    assert f"left out {2 * len(t)} stored runs of an earlier numerics version" in rep.output
    cells = pd.read_csv(tmp_path / "g" / "paper_table1_e_rms_variant.csv")
    assert set(cells["n_ok"] + cells["n_diverged"]) == {2}          # this version's two seeds, not six
    # a study whose runs are all of an older version: the error says why nothing matched
    pq.write_table(older(2000, "old").drop(["numerics"]), store / "summary" / "part-old-c.parquet")
    rep = R.invoke(app, grid + ["--study", "old"])
    assert rep.exit_code == 2 and "earlier numerics version" in rep.output and rep.output.count("\n") == 1, rep.output


def test_an_out_that_cannot_be_written_is_one_line(tmp_path):
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", "-m", "horizon=0.3", "solver.dt=1e-3", "offtraj.points=0", "experiment=paper_table1",
                       "seed=0", "runner.executor=serial", "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for args in (["report", "paper"], ["report", "grid", "--study", "paper_table1", "--x", "variant", "--metric", "e_rms"]):
        rep = R.invoke(app, [*args, "--store", str(store), "--out", str(blocker / "rep")])
        assert rep.exit_code == 2 and rep.output == f"error: --out: cannot create {blocker / 'rep'}: Not a directory\n", \
            rep.output
    assert blocker.read_text() == "x"


def test_a_study_with_two_runs_of_one_seed_in_a_variant_is_refused(tmp_path):
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", "-m", "horizon=0.3,0.5", "solver.dt=1e-3", "offtraj.points=0", "experiment=paper_table1",
                       "seed=0", "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    rep = R.invoke(app, ["report", "paper", "--store", str(store), "--out", str(tmp_path / "rep")])
    assert rep.exit_code == 2 and rep.output.count("\n") == 1, rep.output
    assert "has 2 runs of variant" in rep.output and "differ in horizon" in rep.output, rep.output
    assert not (tmp_path / "rep").exists()


def test_diverged_runs_end_to_end(tmp_path):
    """The authors' Euler step without the projection: runs diverge, are stored with their status
    and time, counted in Table I, and the sweep still exits 0 (divergence is a result)."""
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", "-m", "horizon=2", "solver=euler", "solver.dt=0.01", "record.interval=0.01",
                       "metrics.transient_end=1", "offtraj.points=10",
                       "projection=none", "experiment=paper_table1", "seed=range(0,4)", "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    runs = Store(store).runs()
    div = runs[runs["status"] == "diverged"]
    assert len(div) > 0 and "diverged" in r.output and f"{len(div)} diverged" in r.output, r.output
    assert (div["diverged_at"] > 0).all() and (div["diverged_at"] <= 2).all() and div["offtraj_rms"].isna().all()
    assert runs[runs["status"] == "ok"]["diverged_at"].isna().all()
    rep = R.invoke(app, ["report", "paper", "--store", str(store), "--out", str(tmp_path / "rep")])
    assert rep.exit_code == 0, rep.output
    table = pd.read_csv(tmp_path / "rep" / "table1.csv").set_index("variant")
    counts = div.groupby("variant").size()
    for var in table.index:
        assert table.loc[var, "diverged"] == counts.get(var, 0), var
    ls = R.invoke(app, ["ls", "--store", str(store), "--where", "status=diverged", "--format", "csv"])
    assert ls.exit_code == 0 and ls.output.count("diverged") == len(div), ls.output


def test_holm_from_its_definition():
    from lbexp.report.stats import holm
    ps = [0.01, 0.04, 0.03, math.nan, 0.005]
    # sorted: 0.005 (x4), 0.01 (x3), 0.03 (x2), 0.04 (x1), each at least the one before
    want = [0.03, 0.06, 0.06, math.nan, 0.02]
    got = holm(ps)
    assert np.allclose(got, want, equal_nan=True), got
    assert list(holm([0.5, 0.9])) == [1.0, 1.0] and len(holm([])) == 0


def test_the_paired_table_is_holm_corrected_within_each_family_and_leaves_out_u_rms():
    from lbexp.report.paper import FAMILIES
    from lbexp.report.stats import holm
    rows, paired, verdicts, nulls = tables(_hand_built())
    assert "u_rms" not in {p["metric"] for p in paired}
    every = paired + nulls
    assert {p["family"] for p in every} == set(FAMILIES)
    for fam in FAMILIES:
        # a family: its rows' signed-rank p and the McNemar p of each comparison whose McNemar it holds, once
        mine = [p for p in every if p["family"] == fam]
        comps = list(dict.fromkeys((p["base"], p["variant"]) for p in every if p["mcnemar_family"] == fam))
        mcn = [next(p["mcnemar_p"] for p in every if (p["base"], p["variant"]) == c) for c in comps]
        adj = holm([p["p"] for p in mine] + mcn)
        assert np.allclose([p["p_holm"] for p in mine], adj[:len(mine)], equal_nan=True)
        for c, a in zip(comps, adj[len(mine):]):
            assert all(p["mcnemar_holm"] == a or (a != a) for p in every if (p["base"], p["variant"]) == c)
        assert np.allclose([p["surv_p_holm"] for p in mine], holm([p["surv_p"] for p in mine]), equal_nan=True)
    for v in verdicts:
        assert v["p_holm"] >= v["p"] and v["significant"] == (v["p_holm"] < 0.05 and v["effect"] > 0)
        assert v["family"] == "headline" and v["alpha_test"] == 0.05 / v["family_size"]


def _check_html(out):
    """report.html holds every Table I cell and every figure, and loads nothing from elsewhere."""
    from html.parser import HTMLParser

    class Page(HTMLParser):
        def __init__(self):
            super().__init__()
            self.cells, self.imgs, self.external, self.tags = [], [], [], set()
            self._in = False

        def handle_starttag(self, tag, attrs):
            self.tags.add(tag)
            a = dict(attrs)
            if tag == "img":
                self.imgs.append(a.get("alt"))
            for key in ("src", "href"):
                if key in a and not a[key].startswith("data:"):
                    self.external.append((tag, a[key]))
            self._in = tag == "td"

        def handle_data(self, data):
            if self._in:
                self.cells.append(data)
    page = Page()
    page.feed((out / "report.html").read_text())
    assert not page.external and not {"script", "link", "iframe"} & page.tags, page.external
    assert sorted(page.imgs) == ["fig2", "fig3", "fig4", "layers", "profiles", "seeds"]
    # every cell of the markdown Table I (the same numbers, formatted alike) is a cell of the page
    md = (out / "table1.md").read_text().split("## Every seed")[0]
    rows = [line.strip("|").split(" | ") for line in md.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 9
    for row in rows:
        for cell in row:
            cell = cell.strip().replace(" (none finished)", "")
            assert cell in page.cells, (row[0], cell)
    text = (out / "report.html").read_text()
    for needle in ("Provenance", "numerics", "lbexp run --multirun horizon=0.3", "p (Holm)"):
        assert needle in text, needle


def test_grid_with_a_categorical_x_has_points_not_lines_and_labels_apart(tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", "-m", "horizon=0.05", "solver.dt=1e-3", "offtraj.points=0", "experiment=paper_table1",
                       "metrics.transient_end=0.02", "seed=range(0,3)", "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    figs = []
    real = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (figs.append(self), real(self, *a, **k))[1])
    rep = R.invoke(app, ["report", "grid", "--study", "paper_table1", "--x", "variant", "--metric", "e_rms",
                         "--store", str(store), "--out", str(tmp_path / "g")])
    assert rep.exit_code == 0, rep.output
    ax = figs[0].axes[0]
    drawn = [ln for ln in ax.lines if len(ln.get_xdata()) > 1 and ln.get_linestyle() not in ("None", "", " ")]
    assert not drawn, "categories joined by a line"
    assert ax.containers, "no error bars"
    figs[0].canvas.draw()
    boxes = [t.get_window_extent() for t in ax.get_xticklabels()]
    assert len(boxes) == 9 and not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_a_grid_cell_counts_every_seed():
    from lbexp.report.grid import cells
    from lbexp.report.stats import wilson
    df = pd.DataFrame({"dropout.keep": [3] * 5 + [5] * 3, "e_rms": [1.0, 2.0, 3.0, np.nan, np.nan, 4.0, np.nan, np.nan],
                       "status": ["ok", "ok", "ok", "diverged", "diverged", "ok", "diverged", "diverged"]})
    a, b = cells(df, "dropout.keep", None, "e_rms")
    # sorted 1, 2, 3, inf, inf: the median of every seed is the third; of the finished runs, the second
    assert a["median"] == 3.0 and a["median_finished"] == 2.0 and (a["n_ok"], a["n_diverged"]) == (3, 2)
    assert (a["fail_rate"], a["fail_lo"], a["fail_hi"]) == wilson(2, 5)
    assert b["median"] == math.inf and b["median_finished"] == 4.0          # two of three diverged


def test_the_per_seed_figure_draws_every_seed_a_diverged_run_included():
    from lbexp.report.html import seed_panels
    df = _hand_built()
    df.loc[(df.variant == "dropout") & (df.seed == 3), "status"] = "diverged"
    df.loc[(df.variant == "dnn") & (df.seed == 5), "status"] = "failed"        # no outcome: no panel
    panels = seed_panels(df, ("dnn", "dropout"))
    assert [s for s, _ in panels] == [s for s in range(12) if s != 5]
    assert dict(panels)[3]["dropout"] == ("dropout-3", "diverged") and dict(panels)[3]["dnn"][1] == "ok"


def test_envelope_and_spread_keep_each_stretchs_extremes():
    """What the figures draw of a long curve: per stretch of the pixel width, its min and max (the
    envelope) and a band's least lower and greatest upper value, from their definition."""
    from lbexp.report.figures import envelope, spread
    rng = np.random.default_rng(1)
    t, y = np.arange(1000) * 0.01, rng.normal(size=1000)
    te, ye = envelope(t, y, 7)
    _, lo, hi = spread(t, y, y + 1, 7)
    edges = np.linspace(0, 1000, 8).astype(int)
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        assert ye[2 * k] == y[a:b].min() and ye[2 * k + 1] == y[a:b].max()
        assert lo[k] == y[a:b].min() and hi[k] == (y[a:b] + 1).max()
        assert te[2 * k] == te[2 * k + 1] == t[(a + b) // 2]
    short = y[:10]
    assert envelope(t[:10], short, 7)[1] is short               # short enough: drawn as it is
