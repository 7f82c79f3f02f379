"""Issue 46's red-team cases, each fixed by rule and tested from the behaviour it breaks."""

import re

import pytest

from lbexp.store import Store

from .helpers import TINY, invoke


def test_a_foreign_file_in_failures_is_no_run(tmp_path):
    """A file lbexp did not write in failures/ (not a run id's name) is not listed by ls as a run
    (verify reports it as not ours)."""
    store = tmp_path / "runs"
    r = invoke("run", *TINY, "--store", store)
    assert r.exit_code == 0, r.output
    (store / "failures" / "notes.json").write_text('{"error": "mine"}')
    (store / "failures" / "README.json").write_text("not json")
    assert Store(store).failures() == {}
    r = invoke("ls", "--store", store, "--format", "csv")
    assert r.exit_code == 0 and "notes" not in r.output and "README" not in r.output
    assert len(r.output.strip().splitlines()) == 2           # the header and the one run
    r = invoke("verify", "--store", store)
    assert "notes.json: not a file lbexp writes: left alone" in r.output


def test_the_run_printout_separates_every_name_from_its_value(tmp_path):
    r = invoke("run", *TINY, "--store", tmp_path / "runs")
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.output.splitlines() if ln and not ln.startswith(("run_id", "status"))]
    assert lines and all(re.fullmatch(r"[a-z_]+ {2,}\S+", ln) for ln in lines), lines
    assert any(ln.startswith("proj_active_share ") for ln in lines)


def test_store_text_reaches_the_terminal_escaped(tmp_path):
    """A crafted failure record whose error and config carry terminal escape sequences: ls (table
    and csv) and show print them as escapes, never as the control characters themselves."""
    import json
    store = tmp_path / "runs"
    r = invoke("run", *TINY, "--store", store)
    assert r.exit_code == 0, r.output
    rid = "0123456789abcdef"
    evil = "boom\x1b]0;pwned\x07\x1b[2J\x9b"
    (store / "failures" / f"{rid}.json").write_text(json.dumps(
        {"run_id": rid, "error": evil, "traceback": evil, "cfg": {"plant": {"name": "pa\x1b[31mper"}}}))
    for args in (["ls", "--columns", "run_id,status,plant.name"], ["ls", "--columns", "run_id,plant.name", "--format", "csv"],
                 ["show", rid]):
        r = invoke(*args, "--store", store)
        assert r.exit_code == 0, r.output
        assert not any(c in r.output for c in "\x1b\x07\x9b"), (args, r.output)
        assert "\\x1b" in r.output, (args, r.output)


BIG = "1" + "0" * 400


@pytest.mark.parametrize("override, key", [
    (f"horizon={BIG}", "horizon"),                       # OmegaConf's bare OverflowError converting it to a float
    (f"gains.gamma=[1.0,{BIG}]", "gains.gamma"),
    (f"network.width={BIG}", "network.width"),
    (f"network.width={BIG[:301]}", "network.width"),      # an int whose square overflowed a float in the estimate
    (f"network.width={BIG[:151]}", "network.width"),      # numpy's int64 overflowed in the estimate
    ("network.depth=9999999999", "network.depth"),        # built a tuple of 10^10 layer sizes
    ("dropout.period=1e308", "dropout.period"),          # inf steps: round() raised OverflowError, a traceback
    ("dropout.period=1e300", "dropout.period"),          # 1e303 steps: numpy's C long overflowed in a worker
    ("offtraj.points=100000000000000", "offtraj.points"),   # a 728 TiB allocation in a worker
    ("testset.points=100000000000000", "testset.points"),
    ("network.blocks=100000 network.arch=resnet plant=second gains.alpha=null", "network.blocks"),   # 54 GiB of snapshots
])
def test_a_number_beyond_what_a_run_can_hold_is_refused_before_any_run(tmp_path, override, key):
    for args in (["run", *override.split()], ["run", "--multirun", *override.split(), "seed=0,1"]):
        r = invoke(*args, "--store", tmp_path / "runs")
        assert r.exit_code == 2, r.output
        assert r.output.count("\n") == 1 and r.output.startswith(f"error: {key}: "), r.output
        assert len(r.output) < 400 and not (tmp_path / "runs").exists()


@pytest.mark.parametrize("override", ["gains.gamma_switch=[1e308]", "metrics.transient_end=1e308",
                                      "gains.gamma_switch=[10.00005]"])
def test_a_switch_after_the_horizon_never_happens_and_the_run_finishes(tmp_path, override):
    """Beyond the horizon the whole-number rule does not apply and no step count is formed: these ran,
    failed with OverflowError (or ValueError) and wrote a failure record."""
    r = invoke("run", "dropout=none", "gains=switched", override, "horizon=0.02", "solver.dt=1e-3",
               "offtraj.points=0", "--store", tmp_path / "runs")
    assert r.exit_code == 0 and "ok" in r.output and "failed" not in r.output, r.output


def _lbexp(*args, timeout=60):
    """lbexp in a process of its own: a read that blocks (a FIFO) fails the test by its timeout, not the suite."""
    import subprocess
    import sys
    return subprocess.run([sys.executable, "-m", "lbexp", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def one_run_store(tmp_path_factory):
    root = tmp_path_factory.mktemp("crafted") / "store"
    assert invoke("run", *TINY, "--store", root).exit_code == 0
    return root


def _crafted(one_run_store, tmp_path, name, make):
    """A copy of the one-run store whose file `name` (a config, the marker) is replaced by make(path)."""
    import shutil
    root = tmp_path / "store"
    shutil.copytree(one_run_store, root)
    rid = next((root / "configs").glob("*.yaml")).stem
    path = root / (name.format(rid=rid))
    path.unlink()
    make(path)
    return root, rid


def _fifo(path):
    import os
    os.mkfifo(path)


def _alias_bomb(path):
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 12)]
    path.write_text("\n".join(lines) + "\n")          # 9^12 strings once expanded


def _sparse(path):
    with open(path, "wb") as fh:
        fh.truncate(8 * 2 ** 30)


@pytest.mark.parametrize("make, why", [(_fifo, "not a regular file"), (_alias_bomb, "alias"), (_sparse, "bytes, more than")],
                         ids=["fifo", "alias bomb", "sparse 8 GiB"])
def test_a_crafted_config_is_one_line_never_a_hang_or_a_memory_blowup(one_run_store, tmp_path, make, why):
    """Only regular files are read, their size checked first, YAML without aliases (store/files.read_text
    and load_yaml): a FIFO blocked show and verify forever, an alias bomb exhausted memory, a sparse file
    was read whole."""
    root, rid = _crafted(one_run_store, tmp_path, "configs/{rid}.yaml", make)
    if make is _fifo:       # a read that blocks: in a process of its own, under a timeout
        run = lambda *a: (lambda r: (r.returncode, r.stdout + r.stderr))(_lbexp(*a))   # noqa: E731
    else:
        run = lambda *a: (lambda r: (r.exit_code, r.output))(invoke(*a))     # noqa: E731
    code, out = run("show", rid, "--store", root)
    assert code == 2 and out.count("\n") == 1 and "config" in out and why in out, out
    code, out = run("verify", "--store", root)
    assert code == 1 and rid in out
    assert run("ls", "--store", root)[0] == 0


def test_a_marker_that_is_a_fifo_is_refused(one_run_store, tmp_path):
    root, _ = _crafted(one_run_store, tmp_path, "LBEXP_STORE", _fifo)
    for cmd in ("ls", "verify"):
        r = _lbexp(cmd, "--store", root)
        assert r.returncode == 2 and "LBEXP_STORE" in r.stderr, r.stderr
