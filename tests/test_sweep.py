"""Sweeps: the executors give the same bits, resume after SIGKILL, failures, concurrency, signals,
the store under a sweep (expansion: test_grid.py; batches: test_batches.py; progress: test_progress.py)."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from lbexp.cli import app
from lbexp.config.compose import compose
from lbexp.config.sweep import expand
from lbexp.store import Store
from tests.exact import assert_same_results
from tests.helpers import RUNNER, TINY

TESTS = os.path.dirname(__file__)


def _sweep(store, *args):
    r = RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,4)", "dropout.keep=2,5", *args, "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    return store


def test_serial_process_and_dask_give_identical_bits(tmp_path):
    serial = _sweep(tmp_path / "s", "runner.executor=serial")
    assert len(Store(serial).summary()) == 8
    for other in (_sweep(tmp_path / "p", "runner.workers=2"), _sweep(tmp_path / "o", "runner.workers=1"),
                  _sweep(tmp_path / "d", "runner=dask")):
        assert_same_results(serial, other)


def test_resume_after_sigkill(tmp_path):
    store = tmp_path / "runs"
    args = [sys.executable, "-m", "lbexp", "run", "-m", *TINY, "horizon=0.5", "seed=range(0,24)",
            "runner.workers=2", "--store", str(store), "-q"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((store / "trajectories").glob("*.parquet"))) < 6:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert subprocess.run(args, capture_output=True).returncode == 0
    v = RUNNER.invoke(app, ["verify", "--store", str(store)])
    assert v.exit_code == 0, v.output
    clean = tmp_path / "clean"
    r = RUNNER.invoke(app, ["run", "-m", *TINY, "horizon=0.5", "seed=range(0,24)", "runner.executor=serial", "--store",
                       str(clean), "-q"])
    assert r.exit_code == 0
    assert_same_results(store, clean)
    assert not list(store.rglob(".tmp-*"))


def test_planted_failure_is_recorded_and_the_rest_finish(tmp_path):
    store = tmp_path / "runs"
    r = RUNNER.invoke(app, ["run", "-m", *TINY, "plant=paper,raising", "seed=0,1", "runner.executor=serial",
                       "--config-dir", os.path.join(TESTS, "conf"), "--store", str(store), "-q"])
    assert r.exit_code == 1, r.output
    st = Store(store)
    assert len(st.summary()) == 2 and len(st.failures()) == 2
    fail = next(iter(st.failures().values()))
    assert "planted failure" in fail["error"] and "Traceback" in fail["traceback"]
    ls = RUNNER.invoke(app, ["ls", "--store", str(store), "--where", "status=failed", "--format", "csv"])
    assert ls.exit_code == 0 and ls.output.count("failed") == 2
    # the failures' rows make columns of mixed types; --where still compares values, not their text
    for cond, n in (("network.bias=true", 4), ("network.bias=false", 0), ("seed=1", 2), ("status=ok", 2)):
        ls = RUNNER.invoke(app, ["ls", "--store", str(store), "--where", cond, "--format", "csv"])
        assert ls.exit_code == 0 and ls.output.count("\n") == n + 1, (cond, ls.output)
    again = RUNNER.invoke(app, ["run", "-m", *TINY, "plant=paper,raising", "seed=0,1", "runner.executor=serial",
                           "--config-dir", os.path.join(TESTS, "conf"), "--store", str(store), "-q", "--rerun-failed"])
    assert again.exit_code == 1 and "0 skipped" not in again.output


def test_two_concurrent_sweeps(tmp_path):
    store = tmp_path / "runs"
    args = [sys.executable, "-m", "lbexp", "run", "-m", *TINY, "seed=range(0,16)", "runner.workers=1", "--store",
            str(store), "-q"]
    procs = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stderr.read()
    df = pd.read_parquet(store / "summary")
    assert len(df) == 16 and df["run_id"].is_unique
    assert RUNNER.invoke(app, ["verify", "--store", str(store)]).exit_code == 0


def test_ls_show_verify_compact(tmp_path):
    store = tmp_path / "runs"
    for s in range(3):
        assert RUNNER.invoke(app, ["run", *TINY, f"seed={s}", "--store", str(store)]).exit_code == 0
    before = pd.read_parquet(store / "summary")
    assert len(list((store / "summary").glob("part-*"))) == 3
    r = RUNNER.invoke(app, ["compact", "--store", str(store)])
    assert r.exit_code == 0 and "3 summary part(s) -> 1" in r.output
    pd.testing.assert_frame_equal(before, pd.read_parquet(store / "summary"))
    ls = RUNNER.invoke(app, ["ls", "--store", str(store), "--format", "json", "--where", "seed=1"])
    assert ls.exit_code == 0 and ls.output.count("run_id") == 1
    rid = before["run_id"][0]
    show = RUNNER.invoke(app, ["show", rid[:8], "--store", str(store)])
    assert show.exit_code == 0 and "metrics:" in show.output and "provenance:" in show.output and "dropout:" in show.output
    assert RUNNER.invoke(app, ["verify", "--store", str(store)]).exit_code == 0
    # plant a corrupt trajectory and a missing config: verify names both
    (store / "trajectories" / f"{before['run_id'][1]}.parquet").write_bytes(b"garbage")
    (store / "configs" / f"{before['run_id'][2]}.yaml").unlink()
    v = RUNNER.invoke(app, ["verify", "--store", str(store)])
    assert v.exit_code == 1
    assert before["run_id"][1] in v.output and "not those written" in v.output
    assert before["run_id"][2] in v.output and "config missing" in v.output
    bad = RUNNER.invoke(app, ["ls", "--store", str(store), "--where", "nokey=1"])
    assert bad.exit_code == 2 and "nokey" in bad.output


def test_where_on_bool_and_float_columns(tmp_path):
    store = tmp_path / "runs"
    for extra in (["network.bias=true"], ["network.bias=false"]):
        assert RUNNER.invoke(app, ["run", *TINY, *extra, "--store", str(store)]).exit_code == 0
    for val, want in (("false", False), ("true", True)):
        r = RUNNER.invoke(app, ["ls", "--store", str(store), "--where", f"network.bias={val}", "--format", "json",
                           "--columns", "run_id,network.bias"])
        assert r.exit_code == 0, r.output
        rows = pd.read_json(__import__("io").StringIO(r.output))
        assert len(rows) == 1 and bool(rows["network.bias"][0]) is want
    r = RUNNER.invoke(app, ["ls", "--store", str(store), "--where", "solver.dt=0.001", "--format", "csv"])
    assert r.exit_code == 0 and r.output.count("\n") == 3
    # a value of the wrong type is an error, not an empty list that reads as "no such runs"
    for cond, msg in (("seed=abc", "seed holds a number; 'abc' is not one"),
                      ("network.bias=maybe", "network.bias holds a bool; 'maybe' is not one (allowed: true, false)"),
                      ("network.bias=1", "network.bias holds a bool"), ("seed=true", "seed holds a number")):
        r = RUNNER.invoke(app, ["ls", "--store", str(store), "--where", cond])
        assert r.exit_code == 2 and r.output.startswith(f"error: --where: {cond!r}: {msg}"), r.output
        assert r.output.count("\n") == 1, r.output


@pytest.mark.parametrize("executor", ["runner.executor=serial", "runner.workers=1"])
def test_fail_fast_stops_at_the_first_failure(tmp_path, executor):
    store = tmp_path / "runs"
    args = ["run", "-m", *TINY, "plant=raising,paper", "seed=range(0,4)", executor,
            "--config-dir", os.path.join(TESTS, "conf"), "--store", str(store), "-q"]
    r = RUNNER.invoke(app, args + ["--fail-fast"])
    assert r.exit_code == 1, r.output
    st = Store(store)
    n_failed, n_stored = len(st.failures()), len(st.summary())
    if executor == "runner.executor=serial":
        assert n_failed == 1 and n_stored == 0    # stopped at the first failure
    else:
        # A pool keeps 2 x workers = 2 jobs in flight: the one in flight beside the first
        # failure is recorded, and nothing is started after it.
        assert 1 <= n_failed and n_failed + n_stored <= 2
    assert n_stored < 4                       # the paper runs queued behind it did not all run
    assert not list((store / "claims").iterdir())
    r = RUNNER.invoke(app, args)                   # without --fail-fast the rest finish; failures stay recorded
    assert r.exit_code == 1
    assert len(st.summary()) == 4 and len(st.failures()) == 4


def test_a_stale_plan_skips_runs_another_sweep_stored_meanwhile(tmp_path):
    from lbexp.execution import runner
    store = tmp_path / "runs"
    cfgs = [c for c, _ in expand(TINY + ["seed=range(0,3)"])]
    st = Store(store)
    todo, tally, _ = runner.plan(st, cfgs)       # planned while nothing is stored
    assert len(todo) == 3
    assert RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,3)", "--store", str(store), "-q"]).exit_code == 0
    st.open_for_writing()
    before = st.parts()
    tally = runner.run_jobs(st, todo, tally, runner.Options(executor="serial"))
    assert tally.busy == 3 and tally.done == 0 and st.parts() == before
    # the incremental finished-id cache survives a compaction of the parts it has read
    assert RUNNER.invoke(app, ["compact", "--store", str(store)]).exit_code == 0
    assert set(st.finished_ids()) == {job.run_id for job in todo}


def test_run_files_are_synced_before_the_summary_part_that_points_at_them(tmp_path, monkeypatch):
    """Group commit: run files are renamed in unsynced, and one os.sync() precedes each summary
    part, so after a machine crash no summary row points at a file that was never written out."""
    from lbexp.execution import runner
    from lbexp.store import store as store_mod
    st = Store(tmp_path / "runs").open_for_writing()
    cfgs = [c for c, _ in expand(TINY + ["seed=range(0,3)", "offtraj.points=0"])]
    todo, tally, _ = runner.plan(st, cfgs)
    events, fsynced = [], []
    real_fsync = os.fsync

    def fsync(fd):
        fsynced.append(os.readlink(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd") else "?")
        real_fsync(fd)

    def sync():
        events.append(("sync", len(list((st.root / "trajectories").glob("*.parquet"))),
                       len(list((st.root / "configs").glob("*.yaml"))), len(st.parts())))
    monkeypatch.setattr(store_mod.os, "fsync", fsync)
    monkeypatch.setattr(store_mod.os, "sync", sync)
    runner.run_jobs(st, todo, tally, runner.Options(executor="serial"))
    assert len(st.summary()) == 3 and len(st.parts()) == 1
    # one sync, after all three runs' files were in place and before the part existed
    assert events == [("sync", 3, 3, 0)]
    if fsynced[0] != "?":      # only the summary part was fsynced on its own
        assert len(fsynced) == 1 and "summary" in fsynced[0]
    assert not st.verify()
    st.write_summary([])      # nothing written, nothing to sync
    assert len(events) == 1


def test_the_fork_server_is_started_only_for_the_process_pool():
    code = ("import sys; from multiprocessing import forkserver; from lbexp.execution import executors as runner\n"
            "def started(): return forkserver._forkserver._forkserver_pid is not None\n"
            "runner.prestart(['runner.executor=serial']); runner.prestart(['runner=dask']); a = started()\n"
            "runner.prestart([]); sys.exit(0 if (a, started()) == (False, True) else 1)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_a_store_that_fails_under_a_sweep_is_one_line_not_a_traceback(tmp_path, monkeypatch, executor):
    """The store deleted (or its disk full) while a sweep writes: one line naming --store, exit 2."""
    real, calls = Store.write_run_files, []

    def failing(self, rec):
        calls.append(rec.run_id)
        if len(calls) == 2:
            raise FileNotFoundError(2, "No such file or directory", str(self.root / "trajectories" / "x.parquet"))
        return real(self, rec)
    monkeypatch.setattr(Store, "write_run_files", failing)
    store = tmp_path / "runs"
    r = RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,6)", f"runner.executor={executor}", "--store", str(store),
                       "-q"])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and isinstance(r.exception, SystemExit)
    assert f"--store: cannot write to the store at {store}: No such file or directory" in r.output
    assert len(calls) == 2                       # the sweep stopped at the failure
    # what was written whole is kept: the first run, committed on the way out; the store is sound
    assert list(Store(store).summary()["run_id"]) == calls[:1]
    assert RUNNER.invoke(app, ["verify", "--store", str(store)]).exit_code == 0
    assert not [c for c in (store / "claims").iterdir() if not c.name.startswith(".")]   # all released
    again = RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,6)", "runner.executor=serial", "--store", str(store), "-q"])
    assert again.exit_code == 0 and len(Store(store).summary()) == 6


def test_corrupt_store_files_are_one_line_errors_and_nothing_is_written(tmp_path):
    store = tmp_path / "runs"
    base = ["run", "-m", "horizon=0.3", "solver.dt=1e-3", "offtraj.points=0", "experiment=paper_table1", "seed=0",
            "runner.executor=serial", "--store", str(store), "-q"]
    assert RUNNER.invoke(app, base).exit_code == 0
    rid = sorted(p.stem for p in (store / "trajectories").glob("*.parquet"))[0]

    def listing():
        return sorted((str(p.relative_to(store)), p.stat().st_size) for p in store.rglob("*") if p.is_file())

    def one_line(r, *words):
        assert r.exit_code == 2 and isinstance(r.exception, SystemExit), r.output
        lines = [line for line in r.output.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: --store: ") and all(w in lines[0] for w in words), r.output

    (store / "trajectories" / f"{rid}.parquet").write_bytes(b"junk")
    one_line(RUNNER.invoke(app, ["report", "paper", "--store", str(store), "--out", str(tmp_path / "rep")]),
             f"{rid}.parquet is not a readable trajectory", "--force")
    (store / "configs" / f"{rid}.yaml").write_text("[unclosed")
    one_line(RUNNER.invoke(app, ["show", rid, "--store", str(store)]), f"{rid}.yaml is not a readable config")
    part = next((store / "summary").glob("part-*.parquet"))
    part.write_bytes(b"PAR1 torn")
    before = listing()
    for args in (["ls", "--store", str(store)], base + ["seed=1"],
                 ["report", "paper", "--store", str(store), "--out", str(tmp_path / "rep2")]):
        one_line(RUNNER.invoke(app, args), f"{part.name} is not a readable summary part", "move it out of the store")
    assert listing() == before                     # a refused run wrote nothing, not even a claim
    assert RUNNER.invoke(app, ["verify", "--store", str(store)]).exit_code == 1


def test_an_unreachable_dask_scheduler_is_one_line_and_writes_nothing(tmp_path, monkeypatch):
    import dask.distributed

    def unreachable(address, *a, **k):      # what Client raises after its connect timeout (30 s)
        raise OSError(f"Timed out trying to connect to {address} after 30 s")
    monkeypatch.setattr(dask.distributed, "Client", unreachable)
    store = tmp_path / "runs"
    r = RUNNER.invoke(app, ["run", "-m", *TINY, "seed=0,1", "runner=dask", "runner.address=tcp://127.0.0.1:1",
                       "--store", str(store), "-q"])
    assert r.exit_code == 2 and r.output == ("error: runner.address: cannot reach a Dask scheduler at tcp://127.0.0.1:1 "
                                             "(Timed out trying to connect to tcp://127.0.0.1:1 after 30 s)\n"), r.output
    assert not store.exists()


def test_a_killed_sweep_leaves_no_process_behind(tmp_path):
    """`kill PID` (SIGTERM) stops a sweep as Ctrl-C does: committed, claims released, exit 130. Even
    SIGKILL of the parent alone leaves no worker or fork server asleep: each worker watches it
    (here the killed parent stays a zombie until its output is read, which they must see through)."""
    procs = {}
    for sig in (signal.SIGTERM, signal.SIGKILL):
        store = tmp_path / sig.name
        args = [sys.executable, "-m", "lbexp", "run", "-m", *TINY, "horizon=0.5", "seed=range(0,200)",
                "runner.workers=2", "--store", str(store), "-q"]
        procs[sig] = (store, subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                              start_new_session=True))
    deadline = time.time() + 120
    for sig, (store, proc) in procs.items():
        while time.time() < deadline and len(list((store / "trajectories").glob("*.parquet"))) < 4:
            time.sleep(0.05)
        proc.send_signal(sig)
    for sig, (store, proc) in procs.items():
        err = proc.communicate(timeout=60)[1].decode()

        def group():
            return subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout.split()
        # a worker killed while it compiles a kernel on a cold cache (LLVM holds the GIL, so its
        # watch of the parent cannot run) exits when the compilation ends: up to a loop's, tens of s
        deadline = time.time() + 120
        while group() and time.time() < deadline:
            time.sleep(0.1)
        assert not group(), sig
        if sig == signal.SIGTERM:
            assert proc.returncode == 130 and "Traceback" not in err, err
            assert not [c for c in (store / "claims").iterdir() if not c.name.startswith(".")]
        v = RUNNER.invoke(app, ["verify", "--store", str(store)])
        if sig == signal.SIGTERM:
            assert v.exit_code == 0, v.output
        else:       # what SIGKILL can leave: run files whose summary row was not yet written, listed as orphans
            problems = v.output.strip().splitlines()[:-1] if v.exit_code else []
            assert all("orphan" in line for line in problems), v.output


def test_temporaries_of_a_killed_writer_are_not_store_files(tmp_path):
    st = Store(tmp_path / "runs").open_for_writing()
    for d, name in (("failures", ".tmp-999999-abcd1234-0123456789abcdef.json"),
                    ("trajectories", ".tmp-999999-abcd1234-0123456789abcdef.parquet"),
                    ("configs", ".tmp-999999-abcd1234-0123456789abcdef.yaml")):
        (st.root / d / name).write_text("half writ")      # pathlib's glob matches dot-files
    assert st.failures() == {} and st.verify() == []


def test_signals_wait_for_a_runs_files_and_row(monkeypatch):
    """SIGINT raised inside deferred_signals() arrives after the block, not within it."""
    from lbexp.execution.runner import deferred_signals
    done = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            done.append("after the signal, still inside")
    assert done == ["after the signal, still inside"]


def test_a_sweep_returns_the_rows_it_made_and_reads_only_the_skipped(tmp_path, monkeypatch):
    # issue 25: callers re-read the summary for the numbers the sweep had just made
    from lbexp.execution import runner
    st = Store(tmp_path / "runs")
    first = runner.sweep([compose(TINY + [f"seed={s}"]) for s in (0, 1)], st, runner.Options(executor="serial"))
    stored = st.summary().set_index("run_id")
    for rid, row in first.rows.items():
        assert np.array_equal(row["e_rms"], stored.at[rid, "e_rms"]) and row["status"] == stored.at[rid, "status"]
    calls = []
    real = Store.summary
    monkeypatch.setattr(Store, "summary", lambda self, columns=None: calls.append(columns) or real(self, columns))
    assert set(first.results(st)) == set(first.run_ids) and not calls          # made here: no read
    again = runner.sweep([compose(TINY + [f"seed={s}"]) for s in (0, 1, 2)], st, runner.Options(executor="serial"))
    calls.clear()
    res = again.results(st, columns=["status", "e_rms"])
    assert set(res) == set(again.run_ids) and calls == [["run_id", "status", "e_rms"]]     # one read, for the two skipped
    assert res[first.run_ids[0]]["e_rms"] == first.rows[first.run_ids[0]]["e_rms"]


def test_a_sweep_resolves_each_plant_once_not_once_a_config(tmp_path, monkeypatch):
    # issue 25: the plant was resolved by the cost check, the preflight and each Problem of a batch:
    # three times a config. Now the sweep resolves it once and each batch (the host's lanes, whose
    # loop the suite compiles anyway) once more, in its worker
    from lbexp.core import plants
    from lbexp.core.compiled import target
    from lbexp.execution import runner
    B = target.host_lanes()
    cfgs = [compose(TINY + ["projection.theta_bar=1e6", f"seed={s}"]) for s in range(2 * B)]
    calls = []
    real = plants.get
    monkeypatch.setattr(plants, "get", lambda *a: calls.append(a) or real(*a))
    tally = runner.sweep(cfgs, Store(tmp_path / "runs"), runner.Options(executor="serial"))
    assert len(tally.rows) == 2 * B and len(calls) == 1 + 2, calls
    assert {row["batch"] for row in tally.rows.values()} == {B}


def test_runner_dask_without_the_extra_is_one_line(tmp_path, monkeypatch):
    import importlib.util

    from lbexp.config import validate
    real = importlib.util.find_spec
    monkeypatch.setattr(validate.importlib.util, "find_spec",
                        lambda name, *a: None if name == "distributed" else real(name, *a))
    r = RUNNER.invoke(app, ["run", *TINY, "runner=dask", "--store", str(tmp_path / "runs")])
    assert r.exit_code == 2 and r.output.startswith("error: runner.executor: dask is an optional extra"), r.output
    assert "pip install '.[dask]'" in r.output and not (tmp_path / "runs").exists()


def test_a_sweeps_tally_is_frozen_and_answers_for_its_own_runs_without_reading_the_store(tmp_path, monkeypatch):
    import dataclasses

    from lbexp.execution import runner
    from lbexp.status import Status
    st = Store(tmp_path / "runs")
    cfgs = [c for c, _ in expand(TINY + ["seed=range(0,2)", "offtraj.points=0"])]
    tally = runner.sweep(cfgs, st, runner.Options(executor="serial"))
    assert tally.done == 2 and isinstance(tally.run_ids, tuple) and len(tally.rows) == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        tally.done = 3
    with pytest.raises(TypeError):
        tally.rows["x"] = {}
    # what this sweep made is in the tally: the store is not read for it
    monkeypatch.setattr(Store, "summary", lambda *a, **k: pytest.fail("read the store for a run the sweep made"))
    got = tally.results(st)
    assert set(got) == set(tally.run_ids) and all(r["status"] == Status.OK for r in got.values())
