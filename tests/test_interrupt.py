"""Ctrl-C and SIGTERM stop a run inside the compiled loop, and every worker of a sweep, storing
nothing for the unfinished runs (the loop never returns to Python by itself)."""

import signal
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from lbexp.api import compose, simulate
from lbexp.cli import app
from lbexp.store import Store

# 1e8 RK4 steps of the paper network: minutes, so a run is surely inside the loop when signalled
LONG = ["solver.dt=1e-7", "offtraj.points=10", "--yes"]
STOP_WITHIN_S = 10       # the loop polls every 1024 steps (ms); the bound only says that it stops at all


@pytest.fixture(scope="module", autouse=True)
def warm_cache():
    simulate(compose(["horizon=0.01", "solver.dt=1e-3", "dropout.period=0.005", "dropout.until=0.005",
                      "gains.gamma_switch=[0.005]", "metrics.transient_end=0.005", "offtraj.points=1"]))


def _group(proc):
    return subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout.split()


def _start(args, store):
    proc = subprocess.Popen([sys.executable, "-m", "lbexp", "run", *args, "--store", str(store), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    return proc


def _wait_for_claims(store, n, proc):
    deadline = time.time() + 120
    while time.time() < deadline and len(list((store / "claims").glob("[0-9a-f]*"))) < n:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    # past the compilation's cache load, inside the loop, which is what these tests mean to signal;
    # a signal during the load is test_a_ctrl_c_caught_after_passing_through_exec_exits_130's case
    time.sleep(3.0)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_single_run_stops_on_a_signal_and_stores_nothing(tmp_path, sig):
    store = tmp_path / "runs"
    proc = _start(LONG, store)
    _wait_for_claims(store, 1, proc)
    t = time.perf_counter()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    took = time.perf_counter() - t
    assert took < STOP_WITHIN_S, took
    assert proc.returncode == 130 and b"Traceback" not in err, err
    st = Store(store)
    assert len(st.summary()) == 0 and not st.failures()
    assert not list((store / "trajectories").iterdir()) and not list((store / "claims").glob("[0-9a-f]*"))


def test_every_worker_stops_when_the_sweep_is_sent_sigterm(tmp_path):
    store = tmp_path / "runs"
    proc = _start(["-m", *LONG, "seed=range(0,4)", "runner.workers=2"], store)
    _wait_for_claims(store, 2, proc)
    t = time.perf_counter()
    proc.send_signal(signal.SIGTERM)          # the parent alone, as `kill PID` does
    out, err = proc.communicate(timeout=60)
    deadline = time.time() + STOP_WITHIN_S
    while _group(proc) and time.time() < deadline:
        time.sleep(0.05)
    took = time.perf_counter() - t
    assert not _group(proc) and took < STOP_WITHIN_S, took
    assert proc.returncode == 130 and b"Traceback" not in err, err
    assert len(Store(store).summary()) == 0 and not Store(store).failures()
    assert CliRunner().invoke(app, ["verify", "--store", str(store)]).exit_code == 0


CAUGHT_IN_EXEC = """
import sys
from lbexp import cli
def interrupted_inside_exec(*args, **kwargs):
    exec("raise KeyboardInterrupt")          # as scipy's lazy `exec("from numpy import *")` does
cli.run.run_job = interrupted_inside_exec
if sys.argv[1:] == ["unfixed"]:
    cli.handled_keyboard_interrupt = lambda: None
sys.argv = ["lbexp", "run", "horizon=0.01"]
cli.main()
"""


def test_a_ctrl_c_caught_after_passing_through_exec_exits_130(tmp_path):
    # a Ctrl-C while a run's first import ran exec() of a string ended `python -m lbexp` by SIGINT
    (tmp_path / "kbmain.py").write_text(CAUGHT_IN_EXEC)
    r = subprocess.run([sys.executable, "-m", "kbmain"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 130 and "interrupted:" in r.stderr, (r.returncode, r.stderr)
    unfixed = subprocess.run([sys.executable, "-m", "kbmain", "unfixed"], cwd=tmp_path, capture_output=True)
    if unfixed.returncode == 130:
        pytest.skip("this interpreter does not end by SIGINT after such a Ctrl-C: nothing to fix here")
    assert unfixed.returncode == -signal.SIGINT


# --- a report is written whole or not at all (report/staging.py; issue 46) ---------------------------
def test_a_report_interrupted_while_written_leaves_its_directory_as_it_was(tmp_path):
    from lbexp.report.staging import written
    out = tmp_path / "rep"
    out.mkdir()
    (out / "table1.md").write_text("the report before")
    (out / "mine.txt").write_text("a file of the user's")

    def half(d):
        (d / "table1.md").write_text("half of the new one")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        written(half, out)
    assert (out / "table1.md").read_text() == "the report before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]          # no temporary left behind

    def whole(d):
        (d / "table1.md").write_text("the new one")
        (d / "fig").mkdir()
        (d / "fig" / "a.png").write_bytes(b"png")
        return [f"wrote {d / 'table1.md'}"]

    assert written(whole, out) == [f"wrote {out / 'table1.md'}"]
    assert (out / "table1.md").read_text() == "the new one" and (out / "fig" / "a.png").read_bytes() == b"png"
    assert (out / "mine.txt").read_text() == "a file of the user's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_sigterm_during_report_paper_exits_130_and_keeps_the_old_report(tmp_path):
    store, out = tmp_path / "runs", tmp_path / "rep"
    r = CliRunner().invoke(app, ["run", "-m", "horizon=0.3", "solver.dt=1e-3", "offtraj.points=0",
                                 "experiment=paper_table1", "seed=range(0,3)", "runner.executor=serial",
                                 "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    out.mkdir()
    (out / "table1.md").write_text("the report before")
    proc = subprocess.Popen([sys.executable, "-m", "lbexp", "report", "paper", "--store", str(store), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob(".tmp-*-rep")):    # the report is being written
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the report finished before the signal arrived")
    assert proc.returncode == 130 and "interrupted: the output directory is as it was" in err, err
    assert (out / "table1.md").read_text() == "the report before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep", "runs"]
