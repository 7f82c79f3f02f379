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
