"""User plants are checked before the compiled loop sees them (issue 31, item 7): an import that
raises, a target that is a path, N and X0, each function's arity, and a trial run that sees a
write past `out` (a crash in compiled code), a typing error (numba's 24 lines) and a non-finite
value. Each: exit 2, one line naming plant.target, a fresh store never created."""

import signal
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from lbexp.cli import app

R = CliRunner()
TINY = ["horizon=0.01", "solver.dt=1e-3", "dropout.period=0.004", "dropout.until=0.008",
        "gains.gamma_switch=[0.005]", "metrics.transient_end=0.005", "offtraj.points=0",
        "network.depth=2", "network.width=4", "dropout.keep=2"]


def refused(tmp_path, target, says, *extra):
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", *TINY, "plant.name=custom", f"plant.target={target}", *extra, "--store", str(store)])
    msg = r.output.strip()
    assert r.exit_code == 2, r.output
    assert msg.startswith("error: plant.target: ") and "\n" not in msg and "Traceback" not in msg, msg
    assert says in msg, msg
    assert not store.exists()


@pytest.mark.parametrize("name, source, says", [
    ("raises_on_import", "raise RuntimeError('no licence server')\n", "RuntimeError: no licence server"),
    ("syntax_error", "def f(:\n", "SyntaxError"),
    ("exits_on_import", "import sys\nsys.exit(3)\n", "SystemExit"),
])
def test_a_module_that_fails_to_import_is_one_line(tmp_path, monkeypatch, name, source, says):
    monkeypatch.chdir(tmp_path)
    (tmp_path / f"{name}.py").write_text(source)
    refused(tmp_path, name, says)


@pytest.mark.parametrize("target", ["../etc/passwd", "/etc/passwd", "a b", "mod:../x", "mod:a/b"])
def test_a_target_is_python_names_never_a_path(tmp_path, target):
    refused(tmp_path, target, "is not MODULE or MODULE:ATTR")


@pytest.mark.parametrize("attr, says", [
    ("zero_n", "N = 0 must be an integer from 1 to 100,000"),
    ("huge_n", "N = 1000000000000 must be an integer from 1 to 100,000"),
    ("nan_x0", "X0 = (nan, 1.0) holds a value that is not finite"),
    ("one_arg", "tests.user_plants:one_arg.f takes (x); the contract is f(x, out)"),
    ("untypable", "tests.user_plants:untypable.f(X0, out) does not compile for float64 arrays (TypingError"),
    ("past_out", "tests.user_plants:past_out.f(X0, out) reads or writes past its arrays of N = 2 entries"),
    ("into_x", "tests.user_plants:into_x.f(X0, out) writes into its input x"),
    ("raises_always", "tests.user_plants:raises_always.f(X0, out) raised ValueError: no f here in a trial run"),
])
def test_a_plant_that_breaks_the_contract_is_one_line_before_the_kernel(tmp_path, attr, says):
    refused(tmp_path, f"tests.user_plants:{attr}", says)


def test_the_compiled_trial_sees_a_write_past_out_that_plain_python_would_not(monkeypatch):
    """The guard cells: a write past `out` in compiled code (no IndexError there) is seen."""
    import numpy as np
    from numba import njit

    from lbexp.config import user_plant
    from lbexp.errors import UserError
    from tests import user_plants

    @njit
    def past(x, out):
        out[0] = 1.0
        out[1] = 1.0
        out[2] = 1.0

    obj = type("P", (), {"N": 2, "X0": (1.0, 0.0), "f": past, "xd": user_plants._xd, "xd_dot": user_plants._xd_dot})
    monkeypatch.setattr(past, "py_func", lambda x, out: out.__setitem__(slice(0, 2), 1.0))   # Python that is right
    with pytest.raises(UserError, match="writes past its arrays of N = 2 entries"):
        user_plant._trial("t", obj, 2, (1.0, 0.0))
    buf = np.zeros(3)
    past(np.zeros(2), buf[:2])
    assert buf[2] == 1.0             # the write is real: without the guard it lands in memory not out's


def test_a_worker_that_ignores_the_halt_is_killed_after_the_grace_period():
    """A worker inside code that never polls the halt flag (a plant's f that never returns):
    the sweep's close() kills it GRACE_S after the interrupt, and returns."""
    import psutil

    from lbexp.execution import executors
    pool = executors.Pool(1)
    fut = pool.pool.submit(time.sleep, 120)      # a sleep outlives SIGINT: the handler only sets a flag
    time.sleep(1.0)
    assert fut.running()
    t = time.perf_counter()
    pool.interrupt()
    pids = set(pool._seen)
    assert pids
    import threading
    closing = threading.Thread(target=pool.close, daemon=True)
    closing.start()
    closing.join(executors.GRACE_S + 5)
    took = time.perf_counter() - t
    assert not closing.is_alive() and took < executors.GRACE_S + 5, f"close() still waiting after {took:.1f} s"
    assert not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE for p in pids)


@pytest.mark.slow
def test_a_hung_plant_in_a_pool_stops_on_sigint_and_leaves_no_claim(tmp_path):
    """End to end: SIGINT to a sweep whose worker runs a plant's f that never returns."""
    store = tmp_path / "runs"
    cmd = [sys.executable, "-m", "lbexp", "run", "-m", "horizon=1", "solver.dt=1e-3", "offtraj.points=0",
           "network.depth=2", "network.width=4", "dropout.keep=2", "plant.name=custom",
           "plant.target=tests.user_plants:hanging",
           "seed=0,1", "runner.workers=1", "--store", str(store), "-q"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 240
    while time.time() < deadline and not any((store / "claims").glob("[0-9a-f]*")):
        time.sleep(0.2)
    time.sleep(3)                    # inside the compiled loop, then in f for good
    assert p.poll() is None, p.communicate()[0]
    t = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    assert time.time() - t < 10, out
    assert p.returncode == 130, out
    assert not [c for c in (store / "claims").iterdir() if not c.name.startswith(".")], out


def _workers(parent):
    """The pool workers of sweep `parent`: the children of its fork server."""
    import psutil
    out = []
    for c in psutil.Process(parent).children():
        if "forkserver" in " ".join(c.cmdline()):
            out += c.children()
    return out


def test_a_worker_killed_by_a_signal_is_one_line_and_releases_its_claims(tmp_path):
    """SIGSEGV in a worker (what a crash in compiled code is): the sweep says so in one line, stores
    what finished, releases every claim and leaves no process behind."""
    store = tmp_path / "runs"
    cmd = [sys.executable, "-m", "lbexp", "run", "-m", "horizon=2000", "solver.dt=1e-3", "offtraj.points=0",
           "seed=0,1", "runner.workers=1", "--store", str(store), "-q"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline, workers = time.time() + 120, []
    while time.time() < deadline and not (workers and any((store / "claims").glob("[0-9a-f]*"))):
        time.sleep(0.1)
        workers = _workers(p.pid)
    assert workers, "no worker started"
    time.sleep(0.5)
    for w in workers:
        w.send_signal(signal.SIGSEGV)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 2, out
    assert "error: runner.executor: a worker process died while running" in out and "Traceback" not in out, out
    assert not [c for c in (store / "claims").iterdir() if not c.name.startswith(".")], out


@pytest.mark.parametrize("batched", [False, True])
def test_a_raise_inside_the_compiled_loop_is_the_users_own_exception(batched):
    # offtraj.points=0: the raise comes from the loop itself (the plant's C entry point returns 1,
    # the loop raises PlantError, the host calls f again in Python), not from the off-trajectory metric
    import traceback

    from lbexp.api import compose
    from lbexp.config.plant import plant_of
    from lbexp.core import problem
    from lbexp.core.compiled import host, target
    # the host's lanes: the batched user loop tests/test_batch.py compiles anyway (another width
    # would be another loop to compile, 40 s on an empty cache)
    lanes = target.cpu_target()[1] // 64
    cfgs = [compose(["plant.name=custom", "plant.target=tests.user_plants:raising", "horizon=0.2", "offtraj.points=0",
                     f"seed={s}"]) for s in range(2)]
    ps = [problem.build(c, plant_of(c)) for c in cfgs]
    with pytest.raises(ValueError, match="planted failure") as info:
        host.simulate_batch(ps, lanes) if batched else host.simulate(ps[0])
    last = traceback.extract_tb(info.value.__traceback__)[-1]
    assert last.filename.endswith("user_plants.py") and info.value.__context__ is None


@pytest.mark.parametrize("multirun", [False, True])
def test_a_plant_that_writes_past_out_after_the_trial_fails_the_run_in_one_line(tmp_path, multirun):
    """A write past `out` at a state the trial never visits: compiled, it is bounds-checked
    (core/compiled/bounds.py), so the run fails with the user's IndexError in one line, exit 1,
    a failure record; the same in a single run as in a sweep, never a death by signal."""
    from lbexp.store import Store
    store = tmp_path / "runs"
    cmd = [sys.executable, "-m", "lbexp", "run", *(["-m", "seed=0,1"] if multirun else []), "horizon=0.2",
           "solver.dt=1e-3", "offtraj.points=0", "plant.name=custom", "plant.target=tests.user_plants:past_out_late",
           "--store", str(store), "-q"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    out = (p.stdout + p.stderr).strip()
    assert p.returncode == 1, (p.returncode, out)
    assert "Traceback" not in out and "IndexError" in out, out
    failures = Store(store).failures()
    assert len(failures) == (2 if multirun else 1), out
    assert all("IndexError" in f["error"] for f in failures.values()), failures


def test_a_plant_built_in_python_on_the_hosts_lanes_is_its_single_seed_run():
    """The fast twin of tests/test_batch.py's slow built-in-Python plant test: a Plant made in
    Python (no file: its entry point compiled in this process, jitcache.plant_address), a small
    network, every lane of the host's width, each lane the bits of its single-seed run."""
    import dataclasses

    import numpy as np

    from lbexp.api import compose
    from lbexp.config.plant import plant_of
    from lbexp.core import problem
    from lbexp.core.compiled import host, target
    from tests import user_plants
    lanes = target.cpu_target()[1] // 64
    over = ["horizon=0.04", "solver.dt=1e-3", "dropout.period=0.01", "dropout.until=0.03",
            "gains.gamma_switch=[0.02]", "metrics.transient_end=0.02", "offtraj.points=0", "network.init_std=0.316",
            "network.depth=1", "network.width=3", "dropout.keep=2", "plant.name=custom",
            "plant.target=tests.user_plants:pendulum"]
    ps = []
    for s in range(lanes):
        cfg = compose(over + [f"seed={s}"])
        ps.append(problem.build(cfg, plant_of(cfg)))
    plant = dataclasses.replace(ps[0].plant, name="pendulum, built in Python", f=user_plants._f)
    ps = [dataclasses.replace(p, plant=plant) for p in ps]
    assert host.jitcache.user_module(plant) is None          # no file: the in-process path
    got = host.simulate_batch(ps, lanes)
    for p, g in zip(ps, got):
        one = host.simulate(p)
        assert np.array_equal(g.traj, one.traj, equal_nan=True) and np.array_equal(g.theta_final, one.theta_final)
    assert len({float(g.e_final) for g in got}) == lanes
