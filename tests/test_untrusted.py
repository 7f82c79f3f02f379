"""A store handed over by someone else: nothing read from its contents is trusted (issue 31, items 1-2)."""

import json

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
