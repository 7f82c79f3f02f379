"""Selecting and querying the store: ls conditions, sorting and limits; SQL by DuckDB."""

import io
import json

import pandas as pd
import pytest

from lbexp.store import Store
from tests.helpers import TINY, invoke


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    s = tmp_path_factory.mktemp("q") / "runs"
    assert invoke("run", "-m", *TINY, "seed=range(0,3)", "dropout.keep=2,5", "--study", "a", "--store", s, "-q").exit_code == 0
    assert invoke("run", "-m", "horizon=0.05", "solver.dt=1e-3", "metrics.transient_end=0.02", "offtraj.points=10",
                  "variant=dnn", "seed=0,1", "--study", "b", "--store", s, "-q").exit_code == 0
    return s


def _ls(store, *args):
    r = invoke("ls", "--store", store, "--format", "json", "--columns", "run_id,study,seed,e_rms,dropout.keep", *args)
    assert r.exit_code == 0, r.output
    return pd.read_json(io.StringIO(r.output)) if r.output.strip() != "[]" else pd.DataFrame()


def test_conditions_sorting_and_limits(store):
    runs = Store(store).runs()
    cut = float(runs["e_rms"].median())
    for op, f in (("<", runs.e_rms.lt), ("<=", runs.e_rms.le), (">", runs.e_rms.gt), (">=", runs.e_rms.ge)):
        assert len(_ls(store, "--where", f"e_rms{op}{cut!r}")) == int(f(cut).sum()), op
    assert len(_ls(store, "--where", "seed!=0")) == int((runs.seed != 0).sum())
    assert set(_ls(store, "--where", "seed=0,2")["seed"]) == {0, 2}
    assert len(_ls(store, "--where", "dropout.keep=null")) == 2            # the DNN runs: no dropout
    assert len(_ls(store, "--where", "dropout.keep!=null")) == 6
    out = _ls(store, "--sort", "-e_rms", "--limit", "3")
    assert len(out) == 3 and list(out["e_rms"]) == sorted(runs["e_rms"], reverse=True)[:3]
    out = _ls(store, "--sort", "study", "--sort", "seed")
    assert list(zip(out["study"], out["seed"])) == sorted(zip(runs["study"], runs["seed"]))


@pytest.mark.parametrize("args, words", [
    (["--where", "e_rms>>3"], ["--where: 'e_rms>>3'", "is not a number"]),
    (["--where", "variant<3"], ["'variant<3'", "not a number column"]),
    (["--where", "=3"], ["'=3' is not a condition"]),
    (["--where", "nokey<3"], ["unknown column 'nokey'"]),
    (["--sort", "nokey"], ["--sort: unknown column 'nokey'"]),
    (["--limit", "-1"], ["--limit: must be >= 0"]),
])
def test_a_bad_selection_is_one_line(store, args, words):
    r = invoke("ls", "--store", store, *args)
    assert r.exit_code == 2 and r.output.startswith("error: ") and r.output.count("\n") == 1, r.output
    assert all(w in r.output for w in words), r.output


def test_sql_over_the_store(store):
    r = invoke("query", "select l.study, count(*) as n, median(r.e_rms) as e from runs r join labels l using (run_id) "
                        "group by 1 order by 1", "--store", store, "--format", "json")
    assert r.exit_code == 0, r.output
    got = json.loads(r.output)
    runs = Store(store).runs()
    assert [(g["study"], g["n"]) for g in got] == [("a", 6), ("b", 2)]
    assert got[0]["e"] == pytest.approx(runs[runs.study == "a"]["e_rms"].median(), rel=1e-12)
    rid = runs["run_id"][0]
    assert invoke("tag", rid, "owner=me", "--store", store).exit_code == 0
    r = invoke("query", "select run_id, value from tags where key = 'owner'", "--store", store, "--format", "csv")
    assert r.exit_code == 0 and rid in r.output, r.output
    for sql in ("select count(*) as n from failures", "select count(*) as n from runs_labelled"):
        assert invoke("query", sql, "--store", store).exit_code == 0


def test_bad_sql_and_stores_are_one_line(store, tmp_path):
    for args in (["query", "select nope from runs", "--store", store], ["query", "select 1", "--store", tmp_path / "no"],
                 ["query", "select 1", "--store", store, "--format", "xml"], ["query", "", "--store", store],
                 ["query", f"copy (select 1) to '{tmp_path / 'x.csv'}'", "--store", store],
                 ["query", "select 1; select 2", "--store", store], ["query", "drop view runs", "--store", store]):
        r = invoke(*args)
        assert r.exit_code == 2 and r.output.startswith("error: ") and r.output.count("\n") == 1, r.output
    assert "query: Binder Error" in invoke("query", "select nope from runs", "--store", store).output
    assert not (tmp_path / "x.csv").exists()                  # a query never writes


@pytest.mark.parametrize("sql", [
    "EXPLAIN ANALYZE COPY (select * from runs where false) TO '{part}' (FORMAT parquet)",
    "EXPLAIN ANALYZE COPY (select * from runs) TO '{tmp}/out.parquet' (FORMAT parquet)",
    "select * from read_csv('/etc/passwd')",
    "select * from read_parquet('{part}')",
    "EXPLAIN ANALYZE INSTALL httpfs",
    "EXPLAIN ANALYZE SET enable_external_access = true",
])
def test_a_query_can_neither_write_nor_read_outside_the_store(store, tmp_path, sql):
    # issue 24: the statement filter let EXPLAIN ANALYZE run a COPY over a summary part (8 runs became 7)
    parts = sorted((store / "summary").glob("part-*.parquet"))
    before = {p: p.read_bytes() for p in parts}
    n = len(Store(store).summary())
    r = invoke("query", sql.format(part=parts[0], tmp=tmp_path), "--store", store)
    assert r.exit_code == 2 and r.output.startswith("error: query:") and r.output.count("\n") == 1, r.output
    assert {p: p.read_bytes() for p in sorted((store / "summary").glob("part-*.parquet"))} == before
    assert len(Store(store).summary()) == n and not (tmp_path / "out.parquet").exists()


def test_a_query_still_reads_every_view(store):
    r = invoke("query", "select (select count(*) from runs) as r, (select count(*) from labels) as l, "
               "(select count(*) from runs_labelled) as rl", "--store", store, "--format", "csv")
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[1] == "8,8,8"


def test_an_error_line_quotes_a_long_query_cut(store):
    # issue 24: the error line echoed a 120 KB query whole
    r = invoke("query", "select " + "y" * 120_000 + " from runs", "--store", store)
    assert r.exit_code == 2 and r.output.count("\n") == 1 and len(r.output) < 1000, len(r.output)
    assert "characters)" in r.output


def test_grid_with_one_key_on_both_axes_is_one_line(store, tmp_path):
    r = invoke("report", "grid", "--study", "a", "--x", "dropout.keep", "--y", "dropout.keep", "--metric", "e_rms",
               "--store", store, "--out", tmp_path)
    assert r.exit_code == 2 and r.output.startswith("error: --y: dropout.keep is --x already"), r.output
    assert not list(tmp_path.iterdir())


def test_where_cuts_exactly_on_a_stored_value(store):
    # issue 24: the cut sat between stored values, so < acting as <= passed
    runs = Store(store).runs()
    values = sorted(runs["e_rms"])
    assert len(set(values)) == len(values)
    k = 3
    cut = values[k]                                      # a stored value, written back exactly (repr)
    want = {"<": k, "<=": k + 1, ">": len(values) - k - 1, ">=": len(values) - k}
    for op, n in want.items():
        assert len(_ls(store, "--where", f"e_rms{op}{cut!r}")) == n, op
    # seeds of the store: 0, 1, 2 in study a (two keeps each) and 0, 1 in study b
    for cond, n in (("seed<1", 3), ("seed<=1", 6), ("seed>1", 2), ("seed>=1", 5), ("seed=1", 3), ("seed!=1", 5)):
        assert len(_ls(store, "--where", cond)) == n, cond
