"""The shape-specialised code: tanh, the generated network pass and sums, and their cache.

Everything here is checked for equality to the bit, not to a tolerance: the generated code
is meant to perform the reference's arithmetic in the reference's order.
"""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from numba.core import config

from lbexp.core import activations, network
from lbexp.core.compiled import calls, codegen, jitcache, simd, target


def _inputs(rng):
    edge = [0.0, -0.0, 1e-300, -1e-300, 5e-324, -5e-324, 1e-8, 0.34657359027997264, 0.5, 1.0, 19.1, 19.2,
            30.0, -30.0, 710.0, 1e308, -1e308, np.inf, -np.inf, np.nan]
    z = np.concatenate([rng.normal(0, 3, 200_000), rng.uniform(-1e-3, 1e-3, 20_000), rng.uniform(-25, 25, 20_000),
                        rng.uniform(0.2, 0.4, 20_000), edge])
    return np.concatenate([z, np.zeros(-len(z) % 8)])


@njit
def _tanh8_all(z, out):
    for i in range(0, z.shape[0], 8):
        simd.tanh8(out, i, z[i], z[i + 1], z[i + 2], z[i + 3], z[i + 4], z[i + 5], z[i + 6], z[i + 7])


@njit
def _tanh1_all(z, out):
    for i in range(z.shape[0]):
        out[i] = activations.tanh(z[i])


def test_tanh_eight_lanes_equal_one_lane_bit_for_bit():
    z = _inputs(np.random.default_rng(0))
    a, b = np.empty_like(z), np.empty_like(z)
    _tanh8_all(z, a)
    _tanh1_all(z, b)
    assert np.array_equal(a.view(np.int64), b.view(np.int64))


@njit
def _tanh_narrow_all(z, out2, out4):
    for i in range(0, z.shape[0], 4):
        simd.tanh2(out2, i, z[i], z[i + 1])
        simd.tanh2(out2, i + 2, z[i + 2], z[i + 3])
        simd.tanh4(out4, i, z[i], z[i + 1], z[i + 2], z[i + 3])


def test_tanh_two_and_four_lanes_equal_one_lane_bit_for_bit():
    z = _inputs(np.random.default_rng(2))
    a, b, c = np.empty_like(z), np.empty_like(z), np.empty_like(z)
    _tanh_narrow_all(z, a, b)
    _tanh1_all(z, c)
    assert np.array_equal(a.view(np.int64), c.view(np.int64))
    assert np.array_equal(b.view(np.int64), c.view(np.int64))


def _act_block_call(code, w):
    """A compiled call of act_block with constant code and w, as the generated pass makes it."""
    zs = ", ".join([f"z[{k}]" for k in range(w)] + ["0.0"] * (8 - w))
    ns = {"simd": simd, "njit": njit}
    exec(f"@njit\ndef f(buf, aout, dout, masks, mi, j, c0, z):\n"
         f"    simd.act_block(buf, aout, dout, masks, mi, j, c0, {code}, {w}, {zs})", ns)
    return ns["f"]


@pytest.mark.parametrize("code", simd.VECTOR_CODES)
def test_act_block_is_the_scalar_activation_masked_and_writes_w_lanes_only(code):
    rng = np.random.default_rng(code)
    scale = 0.5 if code == 1 else 1.0    # act_block takes the scaled z: sigmoid's t is tanh(z / 2)
    for w in range(1, 9):
        f = _act_block_call(code, w)
        masks = (rng.random((2, 3, 11)) < 0.5).astype(float)
        for mi, j, c0 in ((1, 2, 11 - w), (0, 0, 0), (1, 1, 3)):   # the first block ends the masks array
            z = rng.normal(0, 4, w)
            buf = np.full(40, 7.0)                # guards: nothing but 2 x w values may change
            aout, dout = 3, 20
            f(buf, aout, dout, masks, mi, j, c0, scale * z)
            m = masks[mi, j, c0:c0 + w]
            a = np.array([activations.act(code, v) for v in z])
            da = np.array([activations.dact(code, v, x) for v, x in zip(z, a)])
            assert np.array_equal(buf[aout + c0:aout + c0 + w], m * a)
            assert np.array_equal(buf[dout + c0:dout + c0 + w], m * da)
            rest = np.ones(40, bool)
            rest[aout + c0:aout + c0 + w] = rest[dout + c0:dout + c0 + w] = False
            assert (buf[rest] == 7.0).all()


def test_tanh_accuracy_against_long_double():
    z = _inputs(np.random.default_rng(1))
    t = np.empty_like(z)
    _tanh1_all(z, t)
    finite = np.isfinite(z)
    ref = np.tanh(z[finite].astype(np.longdouble)).astype(float)
    ulp = np.abs(t[finite] - ref) / np.spacing(np.abs(ref))
    ulp = np.where(ref == 0, np.abs(t[finite]), ulp)    # tanh(+-0) = +-0 exactly
    assert ulp.max() <= 3.0
    assert (ulp == 0).mean() > 0.8                        # correctly rounded for most inputs
    assert np.isnan(t[np.isnan(z)]).all()
    assert t[z == np.inf].tolist() == [1.0] and t[z == -np.inf].tolist() == [-1.0]
    assert math.copysign(1.0, t[np.flatnonzero((z == 0) & np.signbit(z))[0]]) == -1.0   # tanh(-0) = -0
    assert np.array_equal(-t[:1000], np.array([activations.tanh(-v) for v in z[:1000]]))  # odd


SHAPES = [(4, 10, 10, 10, 10, 10, 10, 10, 3),    # the paper's
          (3, 20, 20, 2),                        # wider than the unrolling limit: block loops
          (2, 1, 1),                             # one neuron
          (6, 9, 17, 5),                         # ragged blocks, a wide backward layer
          (5, 3, 4)]


def _net_reference_and_generated(sizes, code, masks, rng):
    sizes = tuple(sizes)
    P = network.n_weights(sizes)
    theta = rng.normal(0, 1.5, P)
    xa = rng.normal(0, 1, sizes[0])
    delta0 = rng.normal(0, 10, sizes[-1])
    out_ref, g_ref = network.grad_e_phi(xa, theta, sizes, masks[0], code, delta0)
    addr = jitcache.net_address(sizes, code)      # what the kernel calls: net_c, by its address
    buf = np.zeros(codegen.buffer_size(sizes))
    buf[:sizes[0]] = xa
    out, dth = np.empty(sizes[-1]), np.empty(P)
    _via_address(addr, theta, np.array(sizes), buf, np.ascontiguousarray(masks), 0, delta0, out, dth)
    return out_ref, g_ref, out, dth


@njit
def _via_address(addr, th, dims, buf, masks, mi, delta0, out, dth):
    calls.call_net(addr, th, dims, buf, masks, mi, delta0, out, dth, 1)


# every shape with tanh, every activation on the small shapes (a large one compiles for ~9 s)
CASES = [(s, 0) for s in SHAPES] + [(s, c) for s in SHAPES[2:] for c in range(1, len(activations.NAMES))]


@pytest.mark.parametrize("sizes, code", CASES)
def test_generated_pass_equals_reference_bit_for_bit(sizes, code):
    rng = np.random.default_rng(hash((sizes, code)) % 2**32)
    k, width = len(sizes) - 2, max(sizes[1:-1])
    for masks in (np.ones((1, k, width)), (rng.random((1, k, width)) < 0.5).astype(float)):
        out_ref, g_ref, out, dth = _net_reference_and_generated(sizes, code, masks, rng)
        assert np.array_equal(out, out_ref)
        assert np.array_equal(dth, g_ref)


def test_slp_setting_is_restored():
    before = config.SLP_VECTORIZE
    with target.slp_vectorize():
        assert config.SLP_VECTORIZE == 1
    assert config.SLP_VECTORIZE == before


def test_generated_module_is_content_addressed_and_written_once(tmp_path, monkeypatch):
    monkeypatch.setenv("LBEXP_KERNEL_DIR", str(tmp_path))
    monkeypatch.setattr(jitcache, "_loaded", {})
    mod = jitcache.module((3, 4, 2), 0)
    files = sorted(p.name for p in tmp_path.glob("lbexp_net_*.py"))
    assert len(files) == 1 and files[0] == os.path.basename(mod.__file__)
    assert (tmp_path / files[0]).read_text() == codegen.source((3, 4, 2), 0)
    stamp = (tmp_path / files[0]).stat().st_mtime_ns
    monkeypatch.setattr(jitcache, "_loaded", {})
    jitcache.module((3, 4, 2), 0)
    assert (tmp_path / files[0]).stat().st_mtime_ns == stamp      # numba's cache keys on it
    assert "# sources: " + codegen.fingerprint() in codegen.source((3, 4, 2), 0)
    jitcache.loop()                 # the shape-independent module
    assert (tmp_path / (codegen.loop_name() + ".py")).read_text() == codegen.loop_source()
    assert "# sources: " + codegen.fingerprint() in codegen.loop_source()


def _cached_functions():
    """Every numba dispatcher with cache=True defined in lbexp.core's modules."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import lbexp.core
    out = []
    for info in pkgutil.walk_packages(lbexp.core.__path__, "lbexp.core."):
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == info.name and obj._cache.__class__.__name__ != "NullCache":
                out.append((info.name, name, obj))
    return out


def test_every_cached_core_function_is_keyed_on_all_core_sources():
    """A cached function carries the machine code of what it inlines or calls from other files
    (plants/__init__.py's dispatchers, the plants'): so each is cached under the fingerprint of all
    of lbexp.core's sources, which the generated kernels carry too."""
    from lbexp.core import numba_cache
    found = _cached_functions()
    assert len(found) >= 30, len(found)
    where = f"core-{numba_cache.fingerprint()}"
    for mod, name, fn in found:
        locator = fn._cache._impl._locator
        assert isinstance(locator, numba_cache.CoreLocator), (mod, name, type(locator))
        assert where in locator.get_cache_path(), (mod, name, locator.get_cache_path())
    assert codegen.fingerprint is numba_cache.fingerprint
    assert "# sources: " + numba_cache.fingerprint() in codegen.loop_source()


def test_the_fingerprint_moves_with_any_core_source(tmp_path):
    import shutil

    from lbexp.core import numba_cache
    copy = tmp_path / "core"
    shutil.copytree(numba_cache.CORE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert numba_cache.fingerprint(copy) == numba_cache.fingerprint()
    for rel in ("plants/two_link.py", "offtraj.py", "compiled/kernel.py"):
        p = copy / rel
        before = p.read_text()
        p.write_text(before + "# edited\n")
        assert numba_cache.fingerprint.__wrapped__(copy) != numba_cache.fingerprint(), rel
        p.write_text(before)


@pytest.mark.slow
def test_an_edited_plant_in_a_copy_of_the_package_is_what_the_kernel_runs(tmp_path):
    """End to end, on a copy of the package with a kernel directory of its own: edit the two-link
    arm's inertia, and the compiled kernel follows the Python reference. (Before, the kernel went on
    running the old M(q): plants/__init__.py's cached mass_inv carried two_link.py's old code.)"""
    import shutil
    pkg = tmp_path / "pkg"
    shutil.copytree(Path(jitcache.__file__).parents[2], pkg / "lbexp",
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(pkg), "LBEXP_KERNEL_DIR": str(tmp_path / "kernels")}
    code = ("import numpy as np, lbexp; assert lbexp.__file__.startswith(%r)\n"
            "from lbexp.api import compose, simulate\n"
            "over = ['plant=two_link', 'gains.alpha=5', 'gains.ke=5', 'gains.ks=0.5', 'horizon=0.05', "
            "'solver.dt=1e-3', 'offtraj.points=0', 'network.depth=1', 'network.width=3', 'dropout.keep=2']\n"
            "k = simulate(compose(over)).traj; r = simulate(compose(over + ['solver.backend=reference'])).traj\n"
            "print(float(np.abs(k - r).max()), float(k[-1, 1]))" % str(pkg))

    def run():
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        gap, last = map(float, out.stdout.split())
        return gap, last
    gap0, last0 = run()
    assert gap0 < 1e-9
    arm = pkg / "lbexp" / "core" / "plants" / "two_link.py"
    text = arm.read_text()
    assert "    c2 = math.cos(q2)\n" in text
    arm.write_text(text.replace("    c2 = math.cos(q2)\n", "    c2 = 0.5 * math.cos(q2)\n", 1))
    gap1, last1 = run()
    assert last1 != last0, "the edit changed nothing"
    assert gap1 < 1e-9, "the kernel ran the old plant"


def test_unwritable_kernel_dir_is_one_clear_line(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    code = "from lbexp.core.compiled import jitcache; jitcache.module((3, 4, 2), 0)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "LBEXP_KERNEL_DIR": str(blocker / "k")})
    assert out.returncode != 0
    assert "cannot write the compiled-kernel cache" in out.stderr and "LBEXP_KERNEL_DIR" in out.stderr


def test_build_takes_a_free_lock_first_and_waits_for_a_held_one(tmp_path):
    # Two workers on a cold cache: while another process compiles one module (holds its lock),
    # build() compiles the other, then waits for the first.
    import fcntl
    import threading
    import types as pytypes
    a, b = (pytypes.SimpleNamespace(__file__=str(tmp_path / f"{n}.py")) for n in "ab")
    done = []
    holder = open(a.__file__ + ".lock", "a")
    fcntl.flock(holder, fcntl.LOCK_EX)                 # "another process" compiling a
    t = threading.Thread(target=jitcache.build, args=([(a, lambda: done.append("a")), (b, lambda: done.append("b"))],))
    t.start()
    t.join(timeout=2.0)
    assert done == ["b"] and t.is_alive()             # b first; a waits for its lock
    fcntl.flock(holder, fcntl.LOCK_UN)
    holder.close()
    t.join(timeout=10.0)
    assert done == ["b", "a"] and not t.is_alive()


def test_a_compilation_says_so_once(tmp_path, monkeypatch, capsys):
    """A network pass compiled for the first time says so on stderr, with an estimate; one found in
    numba's cache (another process's compilation) is loaded silently."""
    monkeypatch.setenv("LBEXP_KERNEL_DIR", str(tmp_path / "kernels"))
    monkeypatch.setattr(jitcache, "_loaded", {})
    sizes = (3, 2, 2)
    jitcache.net_address(sizes, 0)
    err = capsys.readouterr().err
    assert "compiling the kernel for this network shape (one-time, about" in err, err
    monkeypatch.setattr(jitcache, "_loaded", {})            # as a fresh process finds the cache
    jitcache.net_address(sizes, 0)
    assert "compiling" not in capsys.readouterr().err


def test_a_cold_sweep_says_each_compilation_once_wherever_numba_caches(tmp_path):
    """issue 45: a cold main job said "compiling the closed loop" 119 times, once a batch: with
    $NUMBA_CACHE_DIR set, numba put its index there and lbexp looked beside the source. Two workers,
    several batches each, empty caches: each compilation is said once, by the process that compiles;
    the same sweep again, on the warm cache, says nothing."""
    env = {**os.environ, "LBEXP_KERNEL_DIR": str(tmp_path / "kernels"), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    args = [sys.executable, "-m", "lbexp", "run", "-m", "horizon=0.01", "offtraj.points=0", "network.depth=1",
            "network.width=2", "dropout.keep=1", "seed=range(0,24)", "solver.batch=4", "runner.workers=2", "-q"]
    first = subprocess.run(args + ["--store", str(tmp_path / "a")], env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    said = [line for line in first.stderr.splitlines() if line.startswith("compiling")]
    assert sum("the closed loop" in line for line in said) == 1, said
    assert sum("batched kernel" in line for line in said) == 1, said
    again = subprocess.run(args + ["--store", str(tmp_path / "b")], env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "compiling" not in again.stderr, again.stderr


def test_two_processes_on_an_empty_cache_compile_a_pass_once(tmp_path):
    # compile once per machine, not once per worker: started together on an empty kernel
    # directory, one process compiles (holding the module's lock) and the other loads its cache
    env = {**os.environ, "LBEXP_KERNEL_DIR": str(tmp_path / "kernels")}
    code = "from lbexp.core.compiled import jitcache; jitcache.net_address((3, 2, 2, 2), 0)"
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), errs
    said = sum(e.count("compiling the kernel for this network shape") for e in errs)
    assert said == 1, errs
