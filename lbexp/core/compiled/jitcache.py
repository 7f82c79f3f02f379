"""Compiled kernels: generated modules, cached on disk.

Four kinds, all from codegen: the closed loop for the built-in plants and the one for user
plants (loop), once per machine and lbexp version; the network pass, once per network shape and
activation (module, net_address); a plant.target's functions, once per plant file (user_module,
plant_address). Each text is
written to the kernel directory under a name that is the hash of the text (so a change in the
generator never reuses a stale file), imported, and compiled by numba with `cache=True`, whose
object cache sits in __pycache__ beside it. A second process, or a second worker of a sweep,
finds both and compiles nothing.

This is the compile cache, the same kind of I/O as numba's own; the numerics never touch it.
The directory is $LBEXP_KERNEL_DIR, else $XDG_CACHE_HOME/lbexp/kernels, else
~/.cache/lbexp/kernels.

Compilation runs with LLVM's SLP vectoriser switched on for lbexp's kernel alone (target.py says why).
"""

import contextlib
import fcntl
import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

from numba import types

from ..numba_cache import kernel_dir
from . import codegen, composed
from .target import slp_vectorize

_loaded = {}

# The C signature of a generated network pass (codegen's net_c): theta, layer sizes, scratch
# buffer, masks and the masks' three dimensions, mask index, delta0, out, dtheta, and whether to
# run the backward pass.
_F64P = types.CPointer(types.float64)
NET_C_SIG = types.void(_F64P, types.CPointer(types.int64), _F64P, _F64P, types.intp, types.intp, types.intp,
                       types.intp, _F64P, _F64P, _F64P, types.intp)
# The batched pass's (codegen.batch_netb_c): theta, buffer, masks, number of masks, mask offset,
# delta0, out, the update's w0, kth, P and Q (lanes.bwd_layer), all lanes last; its three scalars;
# ||dth||^2 a lane; whether to run the backward pass
NETB_C_SIG = types.void(_F64P, _F64P, _F64P, types.intp, types.intp, _F64P, _F64P, _F64P, _F64P, _F64P, _F64P,
                        _F64P, _F64P, types.intp)
# A user plant's entry point (codegen.plant_entry): which function, t, x, out; 1 if it raised
PLANT_C_SIG = types.int64(types.intp, types.float64, _F64P, _F64P)
# Estimated one-time compilation of the shape-independent loop (lbexp/config/cost.py has the network pass's)
LOOP_COMPILE_S = 10


def _indexed(py_func):
    """Whether numba's on-disk cache holds an index for py_func, asked of numba's own cache: its
    locators decide the directory ($NUMBA_CACHE_DIR, numba_cache.CoreLocator's, or beside the
    source), so the answer is true wherever they put it. (Looking beside the source alone missed
    a $NUMBA_CACHE_DIR, and a cold sweep said "compiling" once a batch.)"""
    from numba.core.caching import FunctionCache
    try:
        return os.path.exists(FunctionCache(py_func)._cache_file._index_path)
    except RuntimeError:                # no locator can cache it: it compiles every time
        return False


def note_compile(fn, what, seconds):
    """Say that `fn` (a cached numba dispatcher) is about to compile: not in this process already,
    and no index in numba's cache. The one line a compilation says, from the process that compiles."""
    if fn.overloads:
        return
    if not _indexed(fn.py_func):
        _say(f"compiling {what} (one-time per machine and lbexp version, about {seconds:.0f} s)")


def _say(text):
    # the one thing the compile cache prints: a compilation is a pause of seconds to minutes, and
    # a silent one reads as a hang (stderr: a sweep's progress and results stay on stdout)
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


@contextlib.contextmanager
def _locked(mod, block=True):
    """Hold the lock file beside a generated module; yields whether it was taken (always, if block)."""
    with open(mod.__file__ + ".lock", "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | (0 if block else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager
def compile_lock(mod):
    """Serialise the first compilation of a generated module across processes on this machine.

    Workers of a sweep start together on a cold cache; without the lock each would compile
    the same kernel (seconds each). With it the first compiles and writes numba's cache, and the
    others, once they hold the lock, load it from disk.
    """
    with _locked(mod):
        yield


def build(tasks):
    """Run each (module, action) under the module's compile lock, first whichever is free.

    Two workers starting on a cold cache thus compile different modules side by side (one the
    loop, the other the network pass) instead of queueing for the same one. An action compiles
    or loads numba's cache, and does nothing if this process has it already, so running it
    after another process compiled the module costs a load.
    """
    pending = list(tasks)
    while pending:
        for i, (mod, action) in enumerate(pending):
            with _locked(mod, block=False) as taken:
                if taken:
                    with slp_vectorize():
                        action()
                    del pending[i]
                    break
        else:                                   # all held elsewhere: wait for the first
            mod, action = pending.pop(0)
            with compile_lock(mod), slp_vectorize():
                action()


def _write_once(path, text):
    """Create `path` with `text` unless it exists; never rewrites it (numba keys its cache on mtime)."""
    if path.exists():
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".py")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        try:
            os.link(tmp, path)            # atomic, and fails if another process got there first
        except FileExistsError:
            pass
    finally:
        os.unlink(tmp)


def _load(name, text):
    path = kernel_dir() / f"{name}.py"
    try:
        _write_once(path, text)
    except OSError as exc:
        raise RuntimeError(f"cannot write the compiled-kernel cache in {path.parent} ({exc.strerror}); "
                           f"set LBEXP_KERNEL_DIR to a writable directory") from None
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def loop(B=1, user=False):
    """The shape-independent closed loop, single-seed or batched over B lanes: simulate_builtin for
    the built-in plants, or simulate_user for every user plant (user=True)."""
    key = ("loop", B, user)
    if key not in _loaded:
        _loaded[key] = _load(codegen.loop_name(B, user), codegen.loop_source(B, user))
    return _loaded[key]


def user_module(plant):
    """The generated module of a plant.target's functions (codegen.user_source); None for a plant
    that is not a plant.target, or whose module has no file (a Plant built in Python)."""
    if not plant.name.startswith("custom:"):
        return None
    target = plant.name[len("custom:"):]
    src = getattr(sys.modules.get(target.partition(":")[0]), "__file__", None)
    if not src:
        return None
    key = (target, Path(src).read_bytes(), plant.n)
    if key not in _loaded:
        text = codegen.user_source(target, hashlib.sha256(key[1]).hexdigest()[:16], plant.n)
        _loaded[key] = _load("lbexp_user_" + hashlib.sha256(text.encode()).hexdigest()[:16], text)
    return _loaded[key]


def plant_task(mod):
    """(module, action) for build(): a plant.target's plant_c as a cfunc."""
    return _cfunc_task(mod, "plant_c", PLANT_C_SIG, lambda: "compiling the functions of this plant (one-time, a few "
                       "seconds)")


_in_process = {}


def plant_address(plant, mod):
    """Address of the plant_c of a user plant (what the user loop takes as plant_code); mod is
    user_module(plant), which the caller has already (it reads the plant's file).

    A plant.target's is cached on disk like the network pass; a Plant built in Python without a
    file (mod None) is compiled in this process, once (numba cannot cache a function it finds in no file)."""
    if mod is not None:
        return _address(mod, plant_task)
    key = (plant.f, plant.xd, plant.xd_dot, plant.n)
    if key not in _in_process:
        from numba import carray, cfunc

        from .bounds import checked
        ns = {"carray": carray, "_f": checked(plant.f), "_xd": checked(plant.xd), "_xd_dot": checked(plant.xd_dot)}
        exec(compile("\n".join(codegen.plant_entry(plant.n)) + "\n", f"<lbexp plant {plant.name}>", "exec"), ns)
        with slp_vectorize():
            _in_process[key] = cfunc(PLANT_C_SIG, error_model="numpy")(ns["plant_c"])
    return _in_process[key].address


def module(sizes, code, slope_lag=False):
    """The generated module for layer sizes `sizes` and activation `code` (imported once per process);
    slope_lag: the authors' phi' evaluation point (deviation.dphi_point)."""
    key = (tuple(int(s) for s in sizes), int(code), bool(slope_lag))
    if key not in _loaded:
        _loaded[key] = net_module(codegen.source(key[0], key[1], slope_lag=key[2]))
    return _loaded[key]


def net_module(text):
    """A network pass's module from its generated text (codegen.source), named by its hash."""
    return _load("lbexp_net_" + hashlib.sha256(text.encode()).hexdigest()[:16], text)


def _cfunc_task(mod, name, sig, message):
    """(module, action) for build(): compile (or load) the generated module's pass `name` as a cfunc
    of signature `sig` (mod._cfunc), saying message() first when numba's cache does not hold it."""
    def action():
        if not hasattr(mod, "_cfunc"):
            from numba import cfunc
            if not _indexed(getattr(mod, name)):
                _say(message())
            mod._cfunc = cfunc(sig, cache=True, error_model="numpy")(getattr(mod, name))
    return mod, action


def _address(mod, task):
    """Address of a generated module's cfunc, built under its lock by the first process to need it."""
    if not hasattr(mod, "_cfunc"):
        build([task(mod)])
    return mod._cfunc.address


def net_task(mod):
    """(module, action) for build(): a network pass's net_c as a cfunc."""
    def message():
        lines = Path(mod.__file__).read_text().count("\n")
        return f"compiling the kernel for this network shape (one-time, about {codegen.compile_seconds(lines):.0f} s)"
    return _cfunc_task(mod, "net_c", NET_C_SIG, message)


def loop_task(mod, fn_name, action):
    """(module, action) for build(): `action` compiles or loads `fn_name` of module `mod` (a loop)."""
    def run():
        note_compile(getattr(mod, fn_name), "the closed loop", LOOP_COMPILE_S)
        action()
    return mod, run


def net_address(sizes, code, slope_lag=False):
    """Address of the compiled network pass (the module's net_c as a cfunc) for the kernel's loop.

    The first process on a machine compiles it (seconds: codegen.compile_seconds), holding the module's lock; the others
    load numba's cache.
    """
    return pass_address(module(sizes, code, slope_lag))


def pass_address(mod):
    """Address of a generated single-seed pass's net_c (module, or composed_module's), compiled as a
    cfunc by the first process to need it."""
    return _address(mod, net_task)


def composed_module(sizes, code, slope_lag, blocks, arch, transposed):
    """The generated pass of a composed network (composed.source): blocks of `sizes` by `arch`."""
    key = ("composed", tuple(int(s) for s in sizes), int(code), bool(slope_lag), int(blocks), int(arch), bool(transposed))
    if key not in _loaded:
        text = composed.source(*key[1:])
        _loaded[key] = _load(composed.name(text), text)
    return _loaded[key]


def batch_module(sizes, code, B):
    """The generated batched pass for `sizes`, activation `code`, B lanes."""
    key = ("batch", tuple(int(s) for s in sizes), int(code), int(B))
    if key not in _loaded:
        text = codegen.batch_source(*key[1:])
        _loaded[key] = _load("lbexp_netb_" + hashlib.sha256(text.encode()).hexdigest()[:16], text)
    return _loaded[key]


def netb_task(mod):
    """(module, action) for build(): a batched pass's netb_c as a cfunc."""
    return _cfunc_task(mod, "netb_c", NETB_C_SIG, lambda: f"compiling the batched kernel for this network shape, "
                       f"{mod.B} lanes (one-time, a few seconds)")


def netb_address(sizes, code, B):
    return _address(batch_module(sizes, code, B), netb_task)
