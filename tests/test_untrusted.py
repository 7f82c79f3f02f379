"""A store handed over by someone else: nothing read from its contents is trusted (issue 31, items 1-2)."""

import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from lbexp.cli import app
from lbexp.store import Store

R = CliRunner()
TINY = ["horizon=0.05", "solver.dt=1e-3", "metrics.transient_end=0.02", "offtraj.points=0", "variant=dnn"]


def invoke(*args):
    return R.invoke(app, [str(a) for a in args])


@pytest.fixture
def store(tmp_path):
    s = tmp_path / "handed" / "runs"
    r = invoke("run", *TINY, "--store", s, "-q")
    assert r.exit_code == 0, r.output
    return s


def _tree(root):
    return sorted((str(p.relative_to(root)), p.stat().st_size) for p in root.rglob("*") if p.is_file())


def _craft(store, replaces):
    """A merged summary part whose metadata names `replaces` (bytes, as a file would hold them)."""
    src = sorted((store / "summary").glob("part-*.parquet"))[0]
    t = pq.read_table(src)
    t = t.replace_schema_metadata({**(t.schema.metadata or {}), b"lbexp.replaces": replaces})
    out = store / "summary" / "part-20991231T000000-000000000000-compact.parquet"
    pq.write_table(t, out)
    src.unlink()            # the crafted part carries the rows
    return out


@pytest.mark.parametrize("target", ["../../victim.txt", "/tmp/../victim.txt", "../summary/x.parquet"])
def test_a_crafted_merged_part_cannot_delete_outside_the_store(store, target):
    outside = store.parent / "victim.txt"
    outside.write_text("keep me")
    part = _craft(store, json.dumps([target]).encode())
    rid = Store(store).runs()["run_id"][0]
    before = _tree(store.parent.parent)
    r = invoke("tag", rid, "k=v", "--store", store)
    assert r.exit_code == 0, r.output
    assert outside.read_text() == "keep me"
    # nothing outside the store changed; inside, the crafted part and the run's row are still there
    after = [f for f in _tree(store.parent.parent) if not f[0].startswith("handed/runs/")]
    assert after == [f for f in before if not f[0].startswith("handed/runs/")]
    assert part.exists() and rid in set(Store(store).runs()["run_id"])
    v = invoke("verify", "--store", store)
    assert v.exit_code != 0 and "lbexp.replaces" in v.output and part.name in v.output, v.output


@pytest.mark.parametrize("meta", [b"5", b'{"a": 1}', b'[5]', b"not json"])
def test_malformed_merge_metadata_is_reported_not_a_traceback(store, meta):
    _craft(store, meta)
    for cmd in (["verify"], ["ls"]):
        r = invoke(*cmd, "--store", store)
        assert "Traceback" not in r.output and r.exception is None or isinstance(r.exception, SystemExit), r.output
    v = invoke("verify", "--store", store)
    if meta != b"not json":       # unparsable metadata reads as a corrupt part, named by its reader
        assert v.exit_code != 0 and "lbexp.replaces" in v.output, v.output
    assert invoke("ls", "--store", store).exit_code == 0


def test_a_stray_temporary_is_left_alone_and_reported(store):
    stray = store / "summary" / ".tmp-abc-x"
    stray.write_text("")
    rid = Store(store).runs()["run_id"][0]
    r = invoke("tag", rid, "k=v", "--store", store)
    assert r.exit_code == 0, r.output
    assert stray.exists()
    v = invoke("verify", "--store", store)
    assert v.exit_code != 0 and ".tmp-abc-x" in v.output and "not a temporary lbexp writes" in v.output, v.output


# -- verify checks every byte it can (item 3) -------------------------------------------------------
def _verify(store):
    v = invoke("verify", "--store", store)
    return v.exit_code, v.output


def test_the_summary_row_records_the_sha256_of_each_file_as_written(store):
    import hashlib
    row = Store(store).runs().iloc[0]
    rid = row["run_id"]
    for name, path in (("trajectory", f"trajectories/{rid}.parquet"), ("layers", f"layers/{rid}.parquet"),
                       ("config", f"configs/{rid}.yaml")):
        assert row[f"sha256.{name}"] == hashlib.sha256((store / path).read_bytes()).hexdigest()


def test_verify_sees_a_trajectory_overwritten_inside_its_pages(store):
    rid = Store(store).runs()["run_id"][0]
    path = store / "trajectories" / f"{rid}.parquet"
    data = bytearray(path.read_bytes())
    data[200:1200] = bytes(1000)           # the footer intact: the file still opens
    path.write_bytes(bytes(data))
    pq.read_metadata(path)
    code, out = _verify(store)
    assert code == 1 and f"{path}: its bytes are not those written" in out, out


@pytest.mark.parametrize("damage", ["missing", "overwritten", "truncated"])
def test_verify_sees_a_missing_or_damaged_layer_table(store, damage):
    """issue 46: a missing or damaged layer table survived planted bugs in store/verify.py. A run whose
    summary row records its layer table's sha256 has one: gone, overwritten inside its pages or cut
    short, verify says so and exits 1."""
    rid = Store(store).runs()["run_id"][0]
    path = store / "layers" / f"{rid}.parquet"
    if damage == "missing":
        path.unlink()
        want = f"run {rid}: layers missing ({path})"
    elif damage == "overwritten":
        data = bytearray(path.read_bytes())
        data[100:400] = bytes(300)
        path.write_bytes(bytes(data))
        want = f"{path}: its bytes are not those written"
    else:
        path.write_bytes(path.read_bytes()[:50])
        want = f"{path}: its bytes are not those written"
    code, out = _verify(store)
    assert code == 1 and want in out, out


def test_verify_sees_a_config_edited_away_from_its_run_id(store):
    rid = Store(store).runs()["run_id"][0]
    path = store / "configs" / f"{rid}.yaml"
    path.write_text(path.read_text().replace("seed: 0", "seed: 7"))
    code, out = _verify(store)
    assert code == 1 and "its bytes are not those written" in out and "does not hash to its run id" in out, out


def test_verify_checks_a_config_against_its_run_id_where_no_digest_was_recorded(store):
    """A run stored before lbexp recorded its files' sha256: the run id is still checked."""
    part = sorted((store / "summary").glob("part-*.parquet"))[0]
    t = pq.read_table(part)
    t = t.set_column(t.schema.get_field_index("sha256.config"), "sha256.config",
                     pa.nulls(t.num_rows, pa.string()))
    pq.write_table(t, part)
    assert _verify(store)[0] == 0
    rid = t.column("run_id")[0].as_py()
    path = store / "configs" / f"{rid}.yaml"
    path.write_text(path.read_text().replace("seed: 0", "seed: 7"))
    code, out = _verify(store)
    assert code == 1 and "does not hash to its run id" in out and "not those written" not in out, out


def test_verify_sees_a_summary_part_without_columns_every_part_holds(store):
    part = sorted((store / "summary").glob("part-*.parquet"))[0]
    pq.write_table(pq.read_table(part).drop_columns(["e_rms", "seed"]), part)
    code, out = _verify(store)
    assert code == 1 and "lacks column(s)" in out and "seed" in out and "e_rms" in out, out


def test_verify_opens_the_studies_database(store):
    (store / "tune").mkdir()
    (store / "tune" / "studies.db").write_bytes(b"not a database" * 100)
    code, out = _verify(store)
    assert code == 1 and "studies.db: not a readable SQLite database" in out, out


def test_verify_reports_files_lbexp_does_not_write_and_reads_none_as_ours(store):
    src = sorted((store / "summary").glob("part-*.parquet"))[0]
    stray = store / "summary" / "part-a b.parquet"       # not a part name lbexp writes: never read
    stray.write_bytes(src.read_bytes())
    (store / "notes.txt").write_text("mine")
    (store / "trajectories" / "README").write_text("mine")
    assert len(Store(store).runs()) == 1                  # the stray copy adds no row
    code, out = _verify(store)
    assert code == 1 and all(f"{p}: not a file lbexp writes" in out
                             for p in (stray, store / "notes.txt", store / "trajectories" / "README")), out
    assert "more than one summary row" not in out


def test_a_run_id_from_a_store_is_never_a_path(store):
    """A summary row whose run_id is '../../x' names no file: verify reports it, show refuses it."""
    outside = store.parent / "x.yaml"
    outside.write_text("seed: 1\n")
    part = sorted((store / "summary").glob("part-*.parquet"))[0]
    t = pq.read_table(part)
    t = t.set_column(0, "run_id", pa.array(["../../x"]))
    pq.write_table(t, part)
    code, out = _verify(store)
    assert code == 1 and "is not a run id lbexp writes" in out, out
    r = invoke("show", "../../x", "--store", store)
    assert r.exit_code == 2 and "not a run id" in r.output and "Traceback" not in r.output, r.output
    assert outside.read_text() == "seed: 1\n"


def test_a_reader_racing_a_merge_lists_the_parts_again(store, monkeypatch):
    """A part compacted away between listing and reading (a tuner merging its trials beside
    `lbexp query`): the reader lists again, no FileNotFoundError, no row twice."""
    from lbexp.store import store as store_mod
    real, calls = store_mod.read_part, []

    def vanishing(path, columns=None):
        calls.append(path)
        if len(calls) == 1:
            raise FileNotFoundError(2, "No such file or directory", str(path))
        return real(path, columns=columns)
    monkeypatch.setattr(store_mod, "read_part", vanishing)
    assert len(Store(store).summary()) == 1 and len(calls) == 2
    r = invoke("query", "select count(*) as n from runs", "--store", store)
    assert r.exit_code == 0 and "Traceback" not in r.output, r.output


def test_a_merged_part_that_names_itself_replaces_nothing(store):
    # were it trusted, the part would replace itself and its rows (the store's only ones) would vanish
    name = "part-20991231T000000-000000000000-compact.parquet"
    part = _craft(store, json.dumps([name]).encode())
    assert part.name == name
    assert len(Store(store).runs()) == 1
    v = invoke("verify", "--store", store)
    assert v.exit_code != 0 and "lbexp.replaces" in v.output, v.output


# --- symbolic links: every write stays inside the store (issue 46) ----------------------------------
def _snapshot(d):
    return sorted((p.name, p.read_bytes()) for p in d.iterdir())


@pytest.mark.parametrize("table", ["claims", "trajectories", "configs", "summary", "tags"])
@pytest.mark.parametrize("command", ["run", "tag"])
def test_a_writer_refuses_a_store_whose_directory_is_a_symbolic_link(store, tmp_path, table, command):
    outside = tmp_path / "outside"
    outside.mkdir()
    # files a careless cleanup would take: a stale claim of a dead process, a temporary of one
    (outside / "0123456789abcdef").write_text("999999@" + __import__("socket").gethostname())
    (outside / ".tmp-999999-0123abcd-x.parquet").write_text("x")
    (outside / "precious").write_text("keep")
    rid = Store(store).summary()["run_id"][0]
    real = store / table
    real.rename(store / f"{table}.moved")
    real.symlink_to(outside, target_is_directory=True)
    before, tree = _snapshot(outside), _tree(store)
    args = ("run", *TINY, "seed=5") if command == "run" else ("tag", rid, "k=v")
    r = invoke(*args, "--store", store)
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1, r.output
    if not (command == "tag" and table == "summary"):     # there the run id is looked up first, and not found
        assert f"{real} is a symbolic link" in r.output, r.output
    assert _snapshot(outside) == before and _tree(store) == tree
    code, out = _verify(store)
    assert code == 1 and f"{real}: a symbolic link" in out


def test_a_lock_that_is_a_dangling_symbolic_link_is_refused_and_creates_nothing(store, tmp_path):
    target = tmp_path / "nowhere" / "created"
    (store / ".lock").symlink_to(target)
    r = invoke("compact", "--store", store)
    assert r.exit_code == 2 and ".lock is a symbolic link" in r.output, r.output
    assert not target.parent.exists()
    code, out = _verify(store)
    assert code == 1 and ".lock: a symbolic link" in out


def test_verify_beside_a_live_sweep_calls_nothing_an_orphan_that_was_committed_meanwhile(store):
    # the race: verify read the summary, then a live sweep committed a run and released its claim,
    # then verify listed the run's files. Modelled by the rows verify read lacking the committed run.
    from lbexp.store import verify as verify_mod
    st = Store(store)
    rid = st.summary()["run_id"][0]
    problems = []
    verify_mod._orphans(st, {}, problems)
    assert not [p for p in problems if "orphan" in p], problems
    # a file whose run no summary row names, now as then, is one
    traj = store / "trajectories" / f"{rid}.parquet"
    (store / "trajectories" / "0123456789abcdef.parquet").write_bytes(traj.read_bytes())
    problems = []
    verify_mod._orphans(st, {}, problems)
    assert [p for p in problems if "orphan" in p] == [
        f"{store / 'trajectories' / '0123456789abcdef.parquet'}: orphan, no summary row names run 0123456789abcdef "
        "(left by a killed sweep; rerunning its configuration replaces it, or delete the file)"]


@pytest.mark.parametrize("table, column", [("summary", "e_rms"), ("labels", "study"), ("tags", "value")])
def test_a_part_whose_column_types_disagree_is_one_line_in_every_reader(store, tmp_path, table, column):
    import pyarrow.compute as pc
    invoke("tag", Store(store).summary()["run_id"][0], "k=v", "--store", store)
    part = sorted((store / table).glob("part-*.parquet"))[0]
    t = pq.read_table(part)
    kind = pa.string() if table == "summary" else pa.int64()
    col = pc.cast(t.column(column), pa.string()) if table == "summary" else pa.array([7] * t.num_rows)
    pq.write_table(t.set_column(t.schema.get_field_index(column), pa.field(column, kind), col),
                   store / table / "part-zz-crafted.parquet")
    def tree():          # compact's lock file, empty, is lbexp's own
        return [f for f in _tree(store) if f[0] != ".lock"]
    before = tree()
    compact = [["compact"]] if table == "summary" else []       # compact merges the summary's parts alone
    for args in [["ls"], ["query", "SELECT count(*) FROM runs"], *compact,
                 ["report", "grid", "--study", "default", "--x", "seed", "--metric", "e_rms", "--out", tmp_path / "g"]]:
        r = invoke(*args, "--store", store)
        assert r.exit_code == 2, (args, r.output)
        assert r.output.startswith("error: --store: ") and "part-zz-crafted.parquet: column" in r.output, (args, r.output)
        assert len(r.output.strip().splitlines()) == 1
    assert tree() == before
    code, out = _verify(store)
    assert code == 1 and "part-zz-crafted.parquet: column" in out


@pytest.mark.parametrize("table", ["trajectories", "layers"])
def test_a_trajectory_or_layer_table_with_a_column_that_is_not_a_number_is_one_line(store, tmp_path, table):
    import pyarrow.compute as pc
    r = invoke("run", *TINY, "seed=1", "--store", store, "-q")
    assert r.exit_code == 0, r.output
    a, b = sorted(Store(store).summary()["run_id"])
    path = store / table / f"{a}.parquet"
    t = pq.read_table(path)
    name = t.column_names[1]
    pq.write_table(t.set_column(1, pa.field(name, pa.string()), pc.cast(t.column(name), pa.string())), path)
    for args in [["plot", a]] + ([["diff", a, b]] if table == "trajectories" else []):   # diff reads no layer table
        r = invoke(*args, "--store", store, "--out", tmp_path / "o")
        assert r.exit_code == 2 and f"column {name} is string, not a number" in r.output, (args, r.output)
        assert len(r.output.strip().splitlines()) == 1
