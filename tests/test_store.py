"""The store under kills and corruption: a compaction or rewrite killed at its worst instant shows no
run twice and the next writer repairs it; `verify` checks every kind of file against its schema."""

import shutil
import subprocess
import sys
import textwrap

import pyarrow.parquet as pq
import pytest

from lbexp.store import Store
from tests.helpers import TINY, invoke


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    s = tmp_path_factory.mktemp("st") / "runs"
    for seed in range(3):                                   # three runs, three summary parts
        r = invoke("run", *TINY, f"seed={seed}", "--study", "s", "--tag", "owner=ana", "--store", s, "-q")
        assert r.exit_code == 0, r.output
    return s


@pytest.fixture
def store(made, tmp_path):
    s = tmp_path / "runs"
    shutil.copytree(made, s)
    return s


# a child that runs `call` on the store and is SIGKILLed by itself at the first removal of a summary
# part: after the merged part is in place, before any old part is gone (the worst instant)
KILLER = textwrap.dedent("""
    import os, pathlib, signal, sys
    from lbexp.store import Store
    real = pathlib.Path.unlink
    def unlink(self, missing_ok=False):
        if self.parent.name == "summary" and self.name.startswith("part-") and self.exists():
            os.kill(os.getpid(), signal.SIGKILL)
        return real(self, missing_ok=missing_ok)
    pathlib.Path.unlink = unlink
    st = Store(sys.argv[1])
    {call}
""")


def _killed(store, call):
    r = subprocess.run([sys.executable, "-c", KILLER.format(call=call), str(store)], capture_output=True)
    assert r.returncode == -9, r.stderr.decode()


def _each_run_once(store, n, verify=True):
    st = Store(store)
    assert len(st.summary()) == n and st.summary()["run_id"].is_unique
    ls = invoke("ls", "--store", store, "--format", "csv", "--columns", "run_id")
    assert ls.exit_code == 0 and ls.output.count("\n") == 1 + n, ls.output
    q = invoke("query", "select count(*) as n, count(distinct run_id) as d from runs", "--store", store,
               "--format", "csv")
    assert q.exit_code == 0 and q.output.splitlines()[1] == f"{n},{n}", q.output
    v = invoke("verify", "--store", store)
    assert v.exit_code == (0 if verify else 1), v.output


def test_a_compaction_killed_before_removing_the_old_parts_shows_each_run_once(store):
    _killed(store, "st.compact()")
    assert len(list((store / "summary").glob("part-*"))) == 4          # merged part and all three old ones
    _each_run_once(store, 3)
    r = invoke("compact", "--store", store)                            # the next writer tidies up
    assert r.exit_code == 0, r.output
    assert len(list((store / "summary").glob("part-*"))) == 1
    _each_run_once(store, 3)


def test_a_rewrite_killed_before_removing_the_old_part_shows_each_run_once(store):
    rid, seed = Store(store).summary()[["run_id", "seed"]].iloc[0]
    # one part holding all three runs, so that deleting one rewrites the part
    assert invoke("compact", "--store", store).exit_code == 0
    _killed(store, f"st.delete_rows([{rid!r}])")
    assert len(list((store / "summary").glob("part-*"))) == 2
    _each_run_once(store, 2, verify=False)          # the deleted run's files wait for its rerun (--force)
    assert rid not in set(Store(store).summary()["run_id"])
    assert invoke("run", *TINY, f"seed={seed}", "--study", "s", "--store", store, "-q").exit_code == 0   # tidies up
    assert len(list((store / "summary").glob("part-*"))) == 2                      # the rewrite and the rerun's
    _each_run_once(store, 3)


def test_a_second_compaction_does_not_merge_duplicates_in(store):
    _killed(store, "st.compact()")
    assert invoke("compact", "--store", store).exit_code == 0
    t = pq.read_table(next((store / "summary").glob("part-*")))
    assert t.num_rows == 3


@pytest.mark.parametrize("kind", ["labels", "tags"])
@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_a_broken_labels_or_tags_part_fails_verify_and_ls_names_it(store, kind, damage):
    # issue 24: verify said ok, and ls blamed a "summary part" with a summary part's remedy
    part = sorted((store / kind).glob("part-*.parquet"))[0]
    data = part.read_bytes()
    part.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"PAR1 not parquet")
    v = invoke("verify", "--store", store)
    assert v.exit_code == 1 and str(part) in v.output, v.output
    ls = invoke("ls", "--store", store)
    assert ls.exit_code == 2 and ls.output.count("\n") == 1, ls.output
    assert f"is not a readable {kind} part" in ls.output and "summary part" not in ls.output, ls.output


def test_a_part_of_the_wrong_schema_fails_verify(store):
    import pyarrow as pa
    part = sorted((store / "labels").glob("part-*.parquet"))[0]
    pq.write_table(pa.table({"run_id": ["x"], "owner": ["y"]}), part)
    v = invoke("verify", "--store", store)
    assert v.exit_code == 1 and "columns ['run_id', 'owner']" in v.output, v.output


def test_a_config_cut_in_half_fails_verify_show_and_diff(store):
    # issue 24: still valid YAML, it passed verify and show printed its missing keys as None
    rid = Store(store).summary()["run_id"][0]
    path = store / "configs" / f"{rid}.yaml"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[: len(lines) // 2]))
    v = invoke("verify", "--store", store)
    assert v.exit_code == 1 and f"{rid}.yaml: config lacks" in v.output, v.output
    for cmd in (["show", rid], ["diff", rid, rid]):
        r = invoke(*cmd, "--store", store)
        assert r.exit_code == 2 and "is not a readable config" in r.output and "lacks" in r.output, r.output


def test_a_truncated_summary_part_does_not_make_its_runs_files_orphans(store):
    # issue 24: verify called the intact files of the part's runs orphans "to delete"
    part = sorted((store / "summary").glob("part-*.parquet"))[0]
    part.write_bytes(part.read_bytes()[:100])
    v = invoke("verify", "--store", store)
    assert v.exit_code == 1 and "unreadable" in v.output and "orphan," not in v.output, v.output
    assert "orphans not checked" in v.output


def test_trajectory_columns_are_the_stored_file_column_for_column(made):
    # what the reports read (pyarrow to numpy, no DataFrame) against pandas' reading of the same file
    import numpy as np
    import pandas as pd
    st = Store(made)
    rid = st.summary()["run_id"].iloc[0]
    cols = st.trajectory_columns(rid)
    want = pd.read_parquet(st.run_files.path("trajectories", rid, ".parquet"))
    assert list(cols) == list(want.columns)
    for name in want.columns:
        assert cols[name].dtype == want[name].dtype and np.array_equal(cols[name], want[name].to_numpy(), equal_nan=True)
    pd.testing.assert_frame_equal(st.trajectory(rid), want)
