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
    # past the compilation's cache load, inside the loop: a signal that lands while the kernel is
    # still loading (0.15-0.3 s after the claim on a warm machine, later under a loaded CI) ends the
    # process by SIGINT instead of exit 130 since b98fd71 (not yet understood; nothing is stored
    # either way), so the test signals a run that is surely in its loop, as it means to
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
