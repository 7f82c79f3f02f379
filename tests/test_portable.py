"""The same bits on every machine (NUMERICS_VERSION 4): a run id names one result whatever CPU
kernel numpy's BLAS or numpy's own loops pick.

Another CPU is simulated on this one by forcing the kernels it would pick: OPENBLAS_CORETYPE
(OpenBLAS's per-CPU kernels, whose summation orders differ) and NPY_DISABLE_CPU_FEATURES (numpy's
SIMD dispatch). Every code path of a run (tests/portable.py's cases) is stored under each, and the
stores must hold equal summary rows and equal digests of every run's files. And no module a run's
numbers pass through calls a BLAS-backed or numpy-ordered sum outside core/sums.py.
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests import portable

ROOT = Path(__file__).resolve().parents[1]


def _cpu_flags():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def _numpy_dispatch():
    """The SIMD targets this numpy dispatches to (all of them disabled in one environment)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__
    except ImportError:                                   # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__
    return " ".join(__cpu_dispatch__)


def environments():
    """name -> environment changes: OpenBLAS's kernels of four CPU generations (those this CPU can
    execute) and numpy with no SIMD dispatch."""
    flags = _cpu_flags()
    out = {"Prescott": {"OPENBLAS_CORETYPE": "Prescott"}, "Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"}}
    if {"avx2", "fma"} <= flags:
        out["Haswell"] = {"OPENBLAS_CORETYPE": "Haswell"}
    if {"avx512f", "avx512bw", "avx512vl", "avx512dq"} <= flags:
        out["SkylakeX"] = {"OPENBLAS_CORETYPE": "SkylakeX"}
    out["no_numpy_simd"] = {"NPY_DISABLE_CPU_FEATURES": _numpy_dispatch()}
    return out


def _fill(store, env, configs):
    out = subprocess.run([sys.executable, "-m", "tests.portable", str(store), "--configs", str(configs)], cwd=ROOT,
                         env={**os.environ, **env}, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return portable.results(store)


def _first_difference(a, b):
    """(run id, column, a's value, b's value) of the first difference between two results(), or None."""
    for rid in sorted(set(a) | set(b)):
        if rid not in a or rid not in b:
            return rid, "(the run itself)", rid in a, rid in b
        for col in sorted(set(a[rid]) | set(b[rid])):
            if a[rid].get(col) != b[rid].get(col):
                return rid, col, a[rid].get(col), b[rid].get(col)
    return None


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return tmp_path_factory.mktemp("portable")


@pytest.fixture(scope="module")
def stores(base):
    """name -> the results() of the store filled under that environment (base / name)."""
    import pickle
    envs = environments()
    cfgs = base / "configs.pickle"             # composed once here (Hydra's compose is most of a fill's time)
    cfgs.write_bytes(pickle.dumps(portable.configs(base)))
    # one at a time: beside the suite's own workers, two more processes would only share the same two cores
    return {name: _fill(base / name, env, cfgs) for name, env in envs.items()}


def test_every_code_path_stores_the_same_rows_and_digests_under_every_cpu_kernel(stores):
    names = sorted(stores)
    assert {"Prescott", "Sandybridge", "no_numpy_simd"} <= set(names)
    ref = stores[names[0]]
    for name in names[1:]:
        diff = _first_difference(ref, stores[name])
        assert diff is None, f"{names[0]} against {name}: run {diff[0]}, column {diff[1]}: {diff[2]!r} != {diff[3]!r}"


def test_a_store_filled_under_other_cpu_kernels_gives_the_same_bits_here(stores, base):
    """The audit a user runs on a store from another machine: filled under OpenBLAS's Prescott
    kernels in another process, six of its runs chosen at random and computed again here."""
    from tests.helpers import invoke
    r = invoke("verify", "--store", base / "Prescott", "--rerun", "6", "--rerun-seed", "1")
    assert r.exit_code == 0, r.output
    assert r.output.count("same bits") == 6


def test_the_cases_exercise_what_they_claim(stores):
    """The comparison means something only where the paths ran: the projection acted, lanes were
    batched, the off-trajectory error and the layer table were computed, each case stored its runs."""
    from lbexp.record.provenance import COLUMNS
    rows = next(iter(stores.values()))
    assert not set(COLUMNS) & set(next(iter(rows.values())))
    assert len(rows) == sum(len(s) for _, s in portable.CASES.values())
    vals = list(rows.values())
    assert max(r["batch"] for r in vals) == 8 and 4 in {r["batch"] for r in vals}
    assert any(float.fromhex(r["proj_rescaled_share"]) > 0 for r in vals)
    assert all(r["offtraj_rms"] != "nan" for r in vals)
    assert all(r["sha256.layers"] and r["sha256.trajectory"] for r in vals)
    for key in ("network.arch", "plant.name", "dropout.policy", "projection.kind", "disturbance.kind"):
        seen = {r[key] for r in vals}
        assert len(seen) >= 2, (key, seen)
    assert {"dense", "resnet", "mono", "chain"} <= {r["network.arch"] for r in vals}
    assert {"paper", "second", "five_state", "two_link", "resnet10", "custom"} <= {r["plant.name"] for r in vals}
    assert {"random", "authors", "keep_last", "file"} <= {r["dropout.policy"] for r in vals}
    assert {"ball", "sigma"} <= {r["projection.kind"] for r in vals}
    assert any(r["disturbance.noise_snr_db"] not in (None, "nan") for r in vals)


@pytest.mark.slow
def test_a_kernel_compiled_for_a_generic_x86_64_gives_the_same_bits(tmp_path, stores, base):
    """numba compiled for no CPU in particular (its own kernel directory: a cache is keyed by CPU)."""
    env = {"NUMBA_CPU_NAME": "generic", "LBEXP_KERNEL_DIR": str(tmp_path / "kernels"),
           "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    got = _fill(base / "generic", env, base / "configs.pickle")
    name = sorted(stores)[0]
    assert _first_difference(stores[name], got) is None


_PASS = """
import sys
import numpy as np
from tests.test_codegen import _net_reference_and_generated
from lbexp.core import activations
from lbexp.core.compiled import target
assert target.cpu_target()[0] == "generic", target.cpu_target()
for sizes in [(5, 3, 4), (2, 1, 1)]:
    for code in range(len(activations.NAMES)):
        rng = np.random.default_rng(sum(sizes) + code)
        k, width = len(sizes) - 2, max(sizes[1:-1])
        for masks in (np.ones((1, k, width)), (rng.random((1, k, width)) < 0.5).astype(float)):
            out_ref, g_ref, out, dth = _net_reference_and_generated(sizes, code, masks, rng)
            assert np.array_equal(out, out_ref) and np.array_equal(dth, g_ref), (sizes, code)
print("same bits")
"""


def test_a_pass_compiled_for_a_generic_x86_64_is_the_reference_bit_for_bit(tmp_path):
    """The fast twin of the slow generic-x86_64 test above: the generated network pass, compiled
    with numba told no CPU in particular (its own caches), on small networks of every activation
    with and without masks, equals the reference (core/network.py) bit for bit, as it does here."""
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "LBEXP_KERNEL_DIR": str(tmp_path / "kernels"),
           "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    r = subprocess.run([sys.executable, "-c", _PASS], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and "same bits" in r.stdout, r.stderr[-3000:]


# ---- no CPU-dependent sum in anything a run stores -------------------------------------------------

# what hands a sum to BLAS or to numpy's own loops, in an order lbexp does not fix
FORBIDDEN = {"norm", "dot", "vdot", "inner", "outer_sum", "matmul", "einsum", "tensordot", "sum", "mean", "nansum",
             "nanmean", "average", "std", "var", "cumsum", "trace", "multi_dot", "lstsq", "solve", "inv", "det",
             "eig", "eigh", "svd", "qr", "cholesky", "kron_sum"}
# where a run's numbers pass: the numerical core, and the one module above it that computes metrics
SCANNED = sorted((ROOT / "lbexp" / "core").rglob("*.py")) + [ROOT / "lbexp" / "execution" / "simulate.py"]
# the allowed helpers: every fixed-order and exactly rounded sum lives there
ALLOWED_MODULES = {"sums.py"}
# test oracles no run calls (test_the_oracles_are_not_on_a_runs_path checks it): the paper's
# Kronecker formula and the composed Jacobian, written as the paper writes them
ORACLES = {("network.py", "jacobian_kron"), ("resnet.py", "jacobian"), ("resnet.py", "input_jacobian")}
MARK = "exact:"        # a comment beside a call that is provably exact (integers, one element)
# lbexp's own fixed-order sums, called by attribute: core/sums.py, and the compiled loops' passes over
# the weights (compiled/weights.py, lanes.py), in the reference's order (tests/test_kernel.py holds them to it)
OWN = {"sums", "weights", "lanes"}


def _violations(path):
    src = path.read_text()
    lines = src.splitlines()
    tree = ast.parse(src)
    out = []
    from_numpy = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                  and (n.module or "").split(".")[0] == "numpy" for a in n.names if a.name in FORBIDDEN}

    def visit(node, func):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            func = node.name
        bad = None
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.MatMult):
            bad = "@"
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in FORBIDDEN:
            receiver = node.func.value
            if not (isinstance(receiver, ast.Name) and receiver.id in OWN):
                bad = ast.unparse(node.func)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in from_numpy:
            bad = node.func.id
        if bad and (path.name, func) not in ORACLES and MARK not in lines[node.lineno - 1]:
            out.append(f"{path.relative_to(ROOT)}:{node.lineno} {bad} (in {func})")
        for child in ast.iter_child_nodes(node):
            visit(child, func)
    visit(tree, None)
    return out


def test_no_blas_or_numpy_ordered_sum_on_a_runs_values():
    found = [v for p in SCANNED if p.name not in ALLOWED_MODULES for v in _violations(p)]
    assert not found, "sums in an order the CPU picks (use core/sums.py, or mark a provably exact one "\
                      f"'# {MARK} why'):\n" + "\n".join(found)


def test_the_scan_finds_what_it_forbids(tmp_path):
    """The scan itself bites: each kind of call it forbids is found, a marked exact one is not."""
    bad = tmp_path / "core_like.py"
    bad.write_text("import numpy as np\nfrom numpy import dot as d\n"
                   "def f(a, b):\n"
                   "    x = np.linalg.norm(a)\n"
                   "    y = a @ b\n"
                   "    z = np.sum(a) + a.sum() + np.dot(a, b) + np.einsum('i,i', a, b) + np.mean(b)\n"
                   "    w = int((a > 0).sum())  # exact: a count of booleans\n"
                   "    v = d(a, b) + sums.norm(a) + lanes.dot(a, b)\n")
    global ROOT
    old, ROOT = ROOT, tmp_path
    try:
        found = _violations(bad)
    finally:
        ROOT = old
    kinds = {v.split(" ")[1] for v in found}
    assert kinds == {"np.linalg.norm", "@", "np.sum", "a.sum", "np.dot", "np.einsum", "np.mean", "d"}, found
    assert not any(":7 " in v for v in found)


def test_the_oracles_are_not_on_a_runs_path():
    """The oracles may use BLAS because no run calls them: nothing in lbexp/ names them but themselves."""
    names = {f for _, f in ORACLES}
    for p in sorted((ROOT / "lbexp").rglob("*.py")):
        tree = ast.parse(p.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef):
                continue
            inside = (p.name, fn.name) in ORACLES
            for node in ast.walk(fn):
                name = node.attr if isinstance(node, ast.Attribute) else (node.id if isinstance(node, ast.Name) else None)
                if name in names and not inside:
                    pytest.fail(f"{p.relative_to(ROOT)}: {fn.name} calls the oracle {name}: a run's path may not use BLAS")


# ---- a mixed cluster ---------------------------------------------------------------------------------

def test_a_dask_cluster_of_mixed_cpu_kernels_stores_the_process_pools_bits(tmp_path):
    """One worker with OpenBLAS's Prescott kernels and numpy without SIMD, one as this machine is: the
    sweep over both stores the rows a process pool stores (tests/exact.py: every metric, every
    trajectory), and both workers computed some of them."""
    pytest.importorskip("dask.distributed")
    import json
    import time

    from lbexp.store import Store
    from tests.exact import assert_same_results
    from tests.helpers import TINY, invoke
    sched = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sched)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)]
    try:
        for extra in ({}, {"OPENBLAS_CORETYPE": "Prescott", "NPY_DISABLE_CPU_FEATURES": _numpy_dispatch()}):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file", str(sched), "--nthreads", "1",
                 "--nworkers", "1", "--no-dashboard"], env={**os.environ, **extra}, cwd=ROOT,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.time() + 120
        while not sched.exists() and time.time() < deadline:
            time.sleep(0.2)
        address = json.loads(sched.read_text())["address"]
        from dask.distributed import Client
        with Client(address) as c:
            c.wait_for_workers(2, timeout=120)
        grid = [*TINY, "seed=range(0,6)", "projection.margin=1.05", "solver.batch=1", "offtraj.points=40"]
        r = invoke("run", "--multirun", *grid, "runner=dask", f"runner.address={address}", "--store",
                   tmp_path / "dask", "-q")
        assert r.exit_code == 0, r.output
        r = invoke("run", "--multirun", *grid, "--store", tmp_path / "pool", "-q")
        assert r.exit_code == 0, r.output
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
    assert_same_results(tmp_path / "dask", tmp_path / "pool")
    a, b = Store(tmp_path / "dask").summary(), Store(tmp_path / "pool").summary()
    assert len(set(a["blas_core"])) == 2, set(a["blas_core"])          # both kinds of worker computed runs
    # every column but provenance and timing, the files' digests included
    assert _first_difference(portable.results(tmp_path / "dask"), portable.results(tmp_path / "pool")) is None
    assert list(b["sha256.layers"].sort_values()) == list(a["sha256.layers"].sort_values())
