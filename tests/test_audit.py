"""lbexp verify --rerun: stored runs computed again here, compared bit for bit with the store's rows
and file digests; old versions named, never rerun; bad input one line, exit 2, nothing written."""

import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from lbexp import NUMERICS_VERSION
from lbexp.store import Store

from .helpers import TINY, invoke

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    store = tmp_path_factory.mktemp("audit") / "runs"
    r = invoke("run", "--multirun", *TINY, "seed=range(0,3)", "projection.margin=1.05", "--store", store, "-q")
    assert r.exit_code == 0, r.output
    return store


def _listing(store):
    return sorted((str(p.relative_to(store)), p.stat().st_size, p.stat().st_mtime_ns) for p in Path(store).rglob("*"))


def _edit_rows(store, edit):
    """Rewrite every summary part with edit(list of row dicts) applied: a store as another machine
    (or a tamperer) might have written it."""
    st = Store(store)
    for part in st.parts():
        t = pq.read_table(part)
        rows = t.to_pylist()
        edit(rows)
        pq.write_table(pa.Table.from_pylist(rows, schema=t.schema), part)


def test_a_sound_store_gives_its_bits_again(filled):
    before = _listing(filled)
    r = invoke("verify", "--store", filled, "--rerun", "all")
    assert r.exit_code == 0, r.output
    assert r.output.count("same bits") == 3 and "3 of 3 rerun run(s) gave the stored bits" in r.output
    assert _listing(filled) == before            # the audited store is only read


def test_k_runs_are_chosen_at_random_and_the_seed_repeats_the_choice(filled):
    a = invoke("verify", "--store", filled, "--rerun", "2", "--rerun-seed", "5")
    b = invoke("verify", "--store", filled, "--rerun", "2", "--rerun-seed", "5")
    assert a.exit_code == 0 and a.output == b.output and a.output.count("same bits") == 2
    seeds = {invoke("verify", "--store", filled, "--rerun", "1", "--rerun-seed", str(s)).output.splitlines()[1]
             for s in range(12)}
    assert len(seeds) > 1                        # not always the same run


def test_every_difference_is_found_and_named_with_both_sides_provenance(filled, tmp_path):
    """A metric off by one ulp in one run, only a file digest in another, only a config column in a
    third: each is reported by its column, and the exit is 1."""
    store = shutil.copytree(filled, tmp_path / "runs")
    ids = sorted(Store(store).finished_ids())

    def edit(rows):
        for row in rows:
            if row["run_id"] == ids[0]:
                row["e_rms"] = float.fromhex(row["e_rms"].hex()) * (1 + 2 ** -52)
            if row["run_id"] == ids[1]:
                row["sha256.layers"] = "0" * 64
            if row["run_id"] == ids[2]:
                row["blas_core"] = "Elsewhere"                 # provenance: not compared
                row["offtraj_max"] = -row["offtraj_max"]
    _edit_rows(store, edit)
    r = invoke("verify", "--store", store, "--rerun", "all")
    assert r.exit_code == 1, r.output
    lines = r.output.splitlines()
    first = {ln.split(":")[0]: ln for ln in lines if ln[:16] in ids}
    assert "first in e_rms:" in first[ids[0]]
    assert "first in sha256.layers:" in first[ids[1]]
    assert "first in offtraj_max:" in first[ids[2]]
    assert "stored on: cpu " in r.output and "blas_core Elsewhere" in r.output
    for name in ("numpy", "numba", "llvmlite", "blas_core"):
        assert f", {name} " in r.output
    assert "0 of 3 rerun run(s) gave the stored bits; 3 did not" in r.output


def test_runs_of_an_older_version_are_named_and_never_rerun(filled, tmp_path):
    store = shutil.copytree(filled, tmp_path / "runs")
    ids = sorted(Store(store).finished_ids())

    def older(rows):
        for row in rows:
            if row["run_id"] != ids[0]:
                row["numerics"] = "3"
    _edit_rows(store, older)
    r = invoke("verify", "--store", store, "--rerun", "all")
    assert r.exit_code == 0, r.output
    assert f"rerun 1 of 1 runs of NUMERICS_VERSION {NUMERICS_VERSION}" in r.output
    assert "not rerun: 2 run(s) of NUMERICS_VERSION 3" in r.output and "never serves them" in r.output

    _edit_rows(store, lambda rows: [row.update(numerics="3") for row in rows])
    r = invoke("verify", "--store", store, "--rerun", "1")
    assert r.exit_code == 2
    assert r.output.count("\n") == 1 and "no runs of NUMERICS_VERSION 4 to rerun (3 of version 3" in r.output


@pytest.mark.parametrize("value, says", [("0", "nothing to rerun"), ("-3", "nothing to rerun"), ("4", "1 to 3"),
                                         ("many", "not a number of runs"), ("1.5", "not a number of runs")])
def test_bad_counts_are_one_line_exit_2_nothing_written(filled, value, says):
    before = _listing(filled)
    r = invoke("verify", "--store", filled, "--rerun", value)
    assert r.exit_code == 2 and r.output.count("\n") == 1 and says in r.output and "--rerun" in r.output, r.output
    assert _listing(filled) == before


def test_a_store_without_runs_is_one_line_exit_2(tmp_path):
    empty = tmp_path / "runs"
    Store(empty).open_for_writing()
    before = _listing(empty)
    r = invoke("verify", "--store", empty, "--rerun", "1")
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "no finished run" in r.output
    assert _listing(empty) == before
    r = invoke("verify", "--store", tmp_path / "nothing", "--rerun", "1")
    assert r.exit_code == 2 and not (tmp_path / "nothing").exists()


def test_verify_and_migrate_say_plainly_that_older_versions_are_never_served(tmp_path):
    """A store of NUMERICS_VERSION 2 (tests/data/store_layout1): migrate keeps its runs under their
    ids and says they are not this version's results; verify says it too."""
    store = tmp_path / "runs"
    shutil.copytree(ROOT / "tests" / "data" / "store_layout1", store)
    r = invoke("migrate", "--store", store)
    assert r.exit_code == 0, r.output
    note = f"of NUMERICS_VERSION 2: kept under their run ids, never served as NUMERICS_VERSION {NUMERICS_VERSION} results"
    assert note in r.output
    r = invoke("migrate", "--store", store)
    assert "nothing to do" in r.output and note in r.output
    r = invoke("verify", "--store", store)
    assert note in r.output
    r = invoke("verify", "--store", store, "--rerun", "1")
    assert r.exit_code == 2 and "no runs of NUMERICS_VERSION 4 to rerun" in r.output and "of version 2" in r.output


def test_a_store_of_version_3_keeps_its_ids_and_is_never_served_as_version_4(tmp_path):
    """Runs stored by an lbexp of NUMERICS_VERSION 3 (made here by one whose version is set to 3
    before anything reads it): verify finds them sound under their own ids, a sweep of the same
    configs computes them anew instead of serving them, ls shows the new runs only, and
    verify --rerun leaves the old ones alone, saying so."""
    store = tmp_path / "runs"
    code = ("import sys, lbexp; lbexp.NUMERICS_VERSION = 3\n"
            "from lbexp.cli import main\n"
            f"sys.argv = ['lbexp', 'run', '--multirun', *{TINY!r}, 'seed=0,1', 'runner.executor=serial', '--store', {str(store)!r}, '-q']\n"
            "main()\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    old = Store(store).summary()
    assert set(old["numerics"]) == {"3"} and len(old) == 2
    r = invoke("verify", "--store", store)
    assert r.exit_code == 0 and "2 of NUMERICS_VERSION 3: kept under their run ids" in r.output, r.output
    r = invoke("run", "--multirun", *TINY, "seed=0,1", "--store", store)
    assert r.exit_code == 0 and "2 ok" in r.output and "0 skipped" in r.output, r.output
    now = Store(store).summary()
    assert len(now) == 4 and not set(now["run_id"][now["numerics"] == "4"]) & set(old["run_id"])
    from lbexp.store.views import current
    rows, n_old = current(Store(store))                  # what every report reads
    assert n_old == 2 and set(rows["numerics"]) == {"4"} and len(rows) == 2
    r = invoke("ls", "--store", store, "--where", "numerics=4", "--format", "csv")
    assert r.exit_code == 0 and not any(rid in r.output for rid in old["run_id"])
    r = invoke("verify", "--store", store, "--rerun", "all")
    assert r.exit_code == 0 and r.output.count("same bits") == 2 and "not rerun: 2 run(s) of NUMERICS_VERSION 3" in r.output
