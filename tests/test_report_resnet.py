"""`lbexp report resnet`: the paired statistics and the code's best-of-N selection, recomputed from
their definitions on the store's own summary."""

import math

import numpy as np
import pandas as pd
from typer.testing import CliRunner

from lbexp.cli import app
from lbexp.report import resnet
from lbexp.store import Store


def test_report_resnet_from_a_store(tmp_path):
    r = CliRunner()
    store = tmp_path / "runs"
    out = r.invoke(app, ["run", "-m", "experiment=resnet_main", "seed=range(0,3)", "horizon=3", "offtraj.points=0",
                         "--store", str(store), "-q"])
    assert out.exit_code == 0, out.output
    rep = r.invoke(app, ["report", "resnet", "--store", str(store), "--out", str(tmp_path / "r")])
    assert rep.exit_code == 0, rep.output
    csv = pd.read_csv(tmp_path / "r" / "resnet.csv")
    assert len(csv) == len(resnet.COMPARISONS) * len(resnet.METRICS)
    summary, _ = Store(store).current()
    by = {v: g.set_index("seed") for v, g in summary[summary["study"] == "resnet_main"].groupby("variant")}
    for _, row in csv.iterrows():
        b, o = by[row["base"]], by[row["other"]]

        def kept(side):
            cost = np.where(side["status"] == "ok", side["e_rms"] ** 2 + 0.01 * side["u_rms"] ** 2, math.inf)
            return side.iloc[int(np.argmin(cost))]
        kb, ko = kept(b), kept(o)
        vb = kb[row["metric"]] if kb["status"] == "ok" else math.inf
        vo = ko[row["metric"]] if ko["status"] == "ok" else math.inf
        want = 0.0 if vb == vo == math.inf else (100.0 if vo < math.inf == vb else (-math.inf if vo == math.inf
                                                                                       else 100 * (vb - vo) / vb))
        assert (row["select_all_pct"] == want) or abs(row["select_all_pct"] - want) <= 1e-4 * abs(want), row.to_dict()
    md = (tmp_path / "r" / "resnet.md").read_text()
    assert "resnet_chain | resnet_res | `e_rms`" in md and "code's selection" in md
    bad = r.invoke(app, ["report", "resnet", "--study", "nope", "--store", str(store), "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "--study" in bad.output and not (tmp_path / "x").exists()


def test_the_best_of_block_selection_over_full_blocks_of_seeds():
    """issue 46: the best-of-block selection was never exercised with a full block (the store test has 3
    seeds, no block of 10). 25 seeds: two full blocks, a partial one left out; in each block each arm
    keeps its run of lowest e_rms^2 + 0.01 u_rms^2 (a diverged run never, unless all did), and
    select_block_pct is the median over blocks of the kept runs' improvement. u_rms is large enough
    that its 0.01 u_rms^2 changes which run is kept."""
    rng = np.random.default_rng(4)
    rows = []
    for v in resnet.VARIANTS:
        for s in range(25):
            lost = v == "resnet_res" and s in (3, 14)
            rows.append({"variant": v, "seed": s, "status": "diverged" if lost else "ok", "learn_layers": 3,
                         **{m: np.nan if lost else float(rng.uniform(*span)) for m, span in
                            (("e_rms", (0.5, 2.0)), ("u_rms", (5.0, 50.0)), ("ferr_rms", (0.5, 2.0)))}})
    df = pd.DataFrame(rows)
    out, _ = resnet.tables(df)
    by = {v: g.set_index("seed").sort_index() for v, g in df.groupby("variant")}
    for row in out:
        b, o = by[row["base"]], by[row["other"]]
        imps = []
        for b0 in (0, 10):
            kept = []
            for side in (b, o):
                blk = side.loc[b0:b0 + 9]
                cost = np.where(blk["status"] == "ok", blk["e_rms"] ** 2 + 0.01 * blk["u_rms"] ** 2, math.inf)
                kept.append(blk.iloc[int(np.argmin(cost))][row["metric"]])
            imps.append(100 * (kept[0] - kept[1]) / kept[0])
        assert row["select_blocks"] == 2, row
        assert row["select_block_pct"] == np.median(imps) or abs(row["select_block_pct"] - np.median(imps)) <= 1e-12 * abs(
            np.median(imps)), (row["base"], row["other"], row["metric"], row["select_block_pct"], imps)


def test_a_layer_table_that_lacks_a_column_is_one_line_naming_the_run():
    """A crafted layer table (a column the other runs of the architecture have is missing) is the
    report's one-line error naming the run, where it was a KeyError."""
    import pytest

    from lbexp.errors import UserError
    good = pd.DataFrame({"t": [0.0, 1.0], "moved_b0_0": [0.0, 0.5], "jac_b0_0": [1.0, 2.0]})
    tables = {"a" * 16: good, "b" * 16: good.drop(columns=["jac_b0_0"])}

    class Layers:
        def layers(self, rid):
            return tables[rid]
    df = pd.DataFrame({"variant": ["resnet_res"] * 2, "status": ["ok"] * 2, "run_id": list(tables)})
    with pytest.raises(UserError, match=f"layer table of run {'b' * 16} lacks jac_b0_0"):
        resnet.learning(Layers(), df)
    tables["b" * 16] = good
    lt = resnet.learning(Layers(), df)
    assert lt["runs"].tolist() == [2] and lt["moved"].tolist() == [0.5] and lt["jac"].tolist() == [1.5]
