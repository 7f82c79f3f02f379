"""A store of the earlier layout: refused with the command that converts it; `lbexp migrate` keeps every row and file."""

import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from typer.testing import CliRunner

from lbexp import NUMERICS_VERSION
from lbexp.cli import app
from lbexp.config.compose import compose
from lbexp.record.identity import run_id
from lbexp.store import Store

R = CliRunner()
OLD = Path(__file__).parent / "data" / "store_layout1"      # written by lbexp at 2a26aae (data/README.md)
S = ["horizon=0.2", "dropout.period=0.02", "dropout.until=0.1", "gains.gamma_switch=[0.1]", "metrics.transient_end=0.1",
     "solver.dt=1e-3", "offtraj.points=50", "record.interval=0.01"]


# old run id -> the id migrate must give it, as literals (computed at 3547d1f; not by the code under test)
NEW_IDS = {"4b280a015edd0601": "7c9daee5f06388a9", "d9fd76a3b61e7f63": "96f0e5d62b7f55c4",
           "573c0cdb62301689": "db6933a10b39fda2", "c5c582c455be9681": "82581b2c1aa1d19f",
           "1c3e807f0581beb0": "db6933a10b39fda2"}          # alpha and beta: one configuration, one run


def invoke(*args):
    return R.invoke(app, [str(a) for a in args])


def _copy(tmp_path):
    store = tmp_path / "runs"
    shutil.copytree(OLD, store)
    for d in ("claims", "failures"):
        (store / d).mkdir(exist_ok=True)
    return store


def test_an_old_store_is_one_line_naming_migrate(tmp_path):
    store = _copy(tmp_path)
    before = sorted(p.relative_to(store) for p in store.rglob("*"))
    for args in (["ls"], ["show", "573c"], ["verify"], ["report", "paper"], ["run", *S]):
        r = invoke(*args, "--store", store)
        assert r.exit_code == 2 and r.output.count("\n") == 1, (args, r.output)
        assert f"convert it with `lbexp migrate --store {store}`" in r.output, r.output
    assert sorted(p.relative_to(store) for p in store.rglob("*")) == before


def test_migrate_keeps_every_result_and_recomputes_ids(tmp_path):
    store = _copy(tmp_path)
    old_rows = pq.read_table(store / "summary").to_pandas()
    r = invoke("migrate", "--store", store)
    assert r.exit_code == 0, r.output
    assert "5 summary rows -> 4 runs (1 merged" in r.output and "5 memberships" in r.output, r.output
    backup = tmp_path / "runs.layout1"
    assert backup.is_dir() and len(list((backup / "trajectories").iterdir())) == 5
    st = Store(store)
    assert invoke("verify", "--store", store).exit_code == 0
    runs = st.runs()
    assert sorted(runs["study"]) == ["alpha"] * 4 + ["beta"]
    # every old row's metrics are there, bit for bit, under the id this release computes for its config
    for _, old in old_rows.iterrows():
        ov = S + [f"seed={old['seed']}", f"dropout.keep={old['dropout.keep']}", "variant=dropout"]
        rid = NEW_IDS[old["run_id"]]
        assert rid == run_id(compose(ov), numerics=int(old["numerics"]))     # the version that computed it
        new = runs[(runs["run_id"] == rid) & (runs["study"] == old["study"])]
        assert len(new) == 1, (old["run_id"], rid)
        for m in ("e_rms", "ferr_rms", "u_paper", "offtraj_rms"):
            assert np.array_equal(new[m].to_numpy(), [old[m]]), m
        assert st.trajectory(rid).equals(pq.read_table(backup / "trajectories" / f"{old['run_id']}.parquet").to_pandas())
    # a sweep of the same grid finds them: it skips them at their NUMERICS_VERSION, else computes
    # this version's runs beside them, and reports pool only the current version's
    current = int(old_rows["numerics"].iloc[0]) == NUMERICS_VERSION
    r = invoke("run", "-m", *S, "variant=dropout", "dropout.keep=3,5", "seed=0,1", "--study", "alpha", "--store", store,
               "-q")
    assert r.exit_code == 0 and ("4 skipped" if current else "4 ok") in r.output, r.output
    assert Store(store).current()[1] == (0 if current else 5)
    again = invoke("migrate", "--store", store)
    assert again.exit_code == 0 and "nothing to do" in again.output


def test_migrate_refuses_when_a_backup_exists(tmp_path):
    store = _copy(tmp_path)
    (tmp_path / "runs.layout1").mkdir()
    r = invoke("migrate", "--store", store)
    assert r.exit_code == 2 and "runs.layout1 exists" in r.output, r.output
    assert invoke("ls", "--store", store).exit_code == 2          # unchanged: still the old layout


def _dead_pid():
    import subprocess
    import sys
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_migration_killed_while_converting_leaves_nothing_behind(tmp_path):
    # issue 24: a hidden .runs.migrating-PID directory stayed for good
    store = _copy(tmp_path)
    half = tmp_path / f".runs.migrating-{_dead_pid()}"
    shutil.copytree(store, half)
    assert invoke("migrate", "--store", store).exit_code == 0
    assert not half.exists() and not list(tmp_path.glob(".runs.migrating-*"))


def test_a_migration_killed_between_its_renames_is_finished_by_the_next(tmp_path):
    store = _copy(tmp_path)
    assert invoke("migrate", "--store", store).exit_code == 0
    rows = len(Store(store).summary())
    os.rename(store, tmp_path / f".runs.migrating-{_dead_pid()}")       # as if killed after the first rename
    r = invoke("migrate", "--store", store)
    assert r.exit_code == 0 and "finished an interrupted migration" in r.output, r.output
    assert len(Store(store).summary()) == rows and invoke("verify", "--store", store).exit_code == 0


def _listing(root):      # the store's lock file, empty, is lbexp's own
    return sorted((str(p.relative_to(root)), p.stat().st_size) for p in root.rglob("*") if p.is_file()
                  and p.name != ".lock")


def test_migrate_from_inside_the_store_is_refused_and_changes_nothing(tmp_path, monkeypatch):
    store = _copy(tmp_path)
    before = _listing(tmp_path)
    for inside, arg in ((store, "."), (store / "summary", "..")):
        monkeypatch.chdir(inside)
        r = invoke("migrate", "--store", arg)
        assert r.exit_code == 2 and "is this shell's directory or holds it" in r.output, r.output
        assert f"lbexp migrate --store {store.name}" in r.output
    assert _listing(tmp_path) == before


def test_a_row_whose_numerics_is_not_a_version_is_one_line_and_changes_nothing(tmp_path):
    import pyarrow as pa
    store = _copy(tmp_path)
    part = sorted((store / "summary").glob("*.parquet"))[0]
    t = pq.read_table(part)
    i = t.schema.get_field_index("numerics")
    pq.write_table(t.set_column(i, pa.field("numerics", pa.string()), pa.array(["abc"] * t.num_rows)), part)
    before = _listing(tmp_path)
    r = invoke("migrate", "--store", store)
    assert r.exit_code == 2 and "numerics 'abc' is not a NUMERICS_VERSION" in r.output, r.output
    assert _listing(tmp_path) == before
