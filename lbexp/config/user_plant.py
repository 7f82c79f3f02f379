"""A user's own plant: plant.name=custom plant.target=MODULE or MODULE:ATTR.

The module (or its attribute ATTR) carries the plant contract of lbexp.core.plants.base: N, X0
and numba-jitted f(x, out), xd(t, out), xd_dot(t, out). MODULE is imported from the Python path,
with the working directory first, so a file my_plant.py beside the command is found.

A plant is checked before the compiled loop sees it (`load`): the import, whatever it raises, is
one line naming plant.target; N and X0; each function's arity; then a trial: each function run
once as plain Python (numpy's indexing is bounds-checked, so a write past `out` is an IndexError,
not the crash it is in compiled code) and once compiled, for the kernel's argument types, with
guard cells around its arrays (a write past them is seen, and a typing error is one line).
"""

import hashlib
import importlib
import inspect
import math
import os
import re
import sys

from ..core.plants.base import Plant
from ..errors import UserError, first_line

KEY = "plant.target"
NAME = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")
MAX_N = 100_000         # states: far beyond a dense network's reach (the first layer has N + 1 inputs)
GUARD = 8               # cells each side of an array in the compiled trial
SENTINEL = -1.2345e300  # what the guard cells hold: a value no plant writes by chance


def split_target(target):
    """(module, attribute or '') of a plant.target, both Python names: never a path."""
    if not target:
        raise UserError("needs MODULE or MODULE:ATTR with plant.name=custom", KEY)
    mod_name, _, attr = str(target).partition(":")
    if not NAME.fullmatch(mod_name) or (attr and not NAME.fullmatch(attr)):
        raise UserError(f"{str(target)[:80]!r} is not MODULE or MODULE:ATTR (dotted Python names, not a path)", KEY)
    return mod_name, attr


def load(target):
    from numba.core.registry import CPUDispatcher
    mod_name, attr = split_target(target)
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        mod = importlib.import_module(mod_name)
        mod = _current(mod)
        obj = mod
        for part in attr.split(".") if attr else ():
            obj = getattr(obj, part)
    except (Exception, SystemExit) as exc:  # a user module may raise anything on import: one line, naming the key
        raise UserError(f"cannot load {target}: {first_line(exc)}", KEY) from None
    missing = [a for a in ("N", "X0", "f", "xd", "xd_dot") if not hasattr(obj, a)]
    if missing:
        raise UserError(f"{target} lacks {', '.join(missing)} (see lbexp/core/plants/base.py)", KEY)
    for fn in ("f", "xd", "xd_dot"):
        if not isinstance(getattr(obj, fn), CPUDispatcher):
            raise UserError(f"{target}.{fn} must be decorated with numba.njit for the compiled kernel", KEY)
    if getattr(obj, "ORDER", 1) != 1:
        raise UserError(f"{target}: ORDER = {obj.ORDER}, but a user plant is first order (x_dot = f(x) + u); "
                        "the second-order family is built in (plant=two_link)", KEY)
    n, x0 = _dimension(target, obj)
    _trial(target, obj, n, x0)
    return Plant(f"custom:{target}", n, x0, obj.f, obj.xd, obj.xd_dot)


def _dimension(target, obj):
    N = obj.N
    if isinstance(N, bool) or not isinstance(N, int) or not 1 <= N <= MAX_N:
        raise UserError(f"{target}: N = {str(N)[:40]} must be an integer from 1 to {MAX_N:,} (the state's dimension)",
                        KEY)
    try:
        x0 = tuple(float(v) for v in obj.X0)
    except (TypeError, ValueError):
        raise UserError(f"{target}: X0 must be a tuple of N = {N} numbers", KEY) from None
    if len(x0) != N:
        raise UserError(f"{target}: len(X0) = {len(x0)} but N = {N}", KEY)
    if not all(math.isfinite(v) for v in x0):
        raise UserError(f"{target}: X0 = {obj.X0} holds a value that is not finite", KEY)
    return N, x0


def _trial(target, obj, n, x0):
    import numpy as np
    from numba.core.errors import NumbaError
    xd0 = np.zeros(n)       # x_d(0), filled by the first call
    # (function, first argument, its name): x_d and its derivative at t = 0 and 1, f at X0 and at x_d(0)
    calls = [("xd", 0.0, "0"), ("xd", 1.0, "1"), ("xd_dot", 0.0, "0"), ("xd_dot", 1.0, "1"),
             ("f", np.array(x0), "X0"), ("f", xd0, "x_d(0)")]
    for fn in ("f", "xd", "xd_dot"):
        params = [p for p in inspect.signature(getattr(obj, fn).py_func).parameters.values()]
        if len(params) != 2 or any(p.kind not in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) for p in params):
            raise UserError(f"{target}.{fn} takes ({', '.join(p.name for p in params)}); the contract is "
                            f"{fn}({'x' if fn == 'f' else 't'}, out)", KEY)
    for fn, arg, name in calls:
        what = f"{target}.{fn}({name}, out)"
        # plain Python: numpy checks every index
        out = np.zeros(n)
        x = arg.copy() if isinstance(arg, np.ndarray) else arg
        try:
            getattr(obj, fn).py_func(x, out)
        except IndexError as exc:
            raise UserError(f"{what} reads or writes past its arrays of N = {n} entries ({first_line(exc)})",
                            KEY) from None
        except Exception as exc:
            raise UserError(f"{what} raised {first_line(exc)} in a trial run", KEY) from None
        # compiled, for the kernel's types, with guard cells either side of each array
        buf = np.full(n + 2 * GUARD, SENTINEL)
        out = buf[GUARD:GUARD + n]
        xbuf = np.full(n + 2 * GUARD, SENTINEL)
        if isinstance(arg, np.ndarray):
            xbuf[GUARD:GUARD + n] = arg
            x = xbuf[GUARD:GUARD + n]
        else:
            x = arg
        try:
            getattr(obj, fn)(x, out)
        except NumbaError as exc:
            raise UserError(f"{what} does not compile for float64 arrays ({first_line(exc)})", KEY) from None
        except Exception as exc:
            raise UserError(f"{what} raised {first_line(exc)} in a trial run", KEY) from None
        edges = np.r_[buf[:GUARD], buf[GUARD + n:], xbuf[:GUARD], xbuf[GUARD + n:]]
        if np.any(edges != SENTINEL):
            raise UserError(f"{what} writes past its arrays of N = {n} entries (compiled, that is a crash)", KEY)
        if isinstance(arg, np.ndarray) and not np.array_equal(x, arg):
            raise UserError(f"{what} writes into its input x; it may write `out` only", KEY)
        if not np.all(np.isfinite(out)):
            raise UserError(f"{what} gives {out[~np.isfinite(out)][0]}: not finite", KEY)
        if fn == "xd" and name == "0":
            xd0[:] = out


def _current(mod):
    """`mod`, re-imported if its file changed since it was imported in this process (a notebook
    that edits my_plant.py between runs): the code run is the code the run_id's digest names."""
    path = getattr(mod, "__file__", None)
    if not path or not os.path.isfile(path):
        return mod
    with open(path, "rb") as fh:
        digest = hashlib.sha256(fh.read()).hexdigest()
    if getattr(mod, "_lbexp_digest", digest) != digest:
        mod = importlib.reload(mod)
    mod._lbexp_digest = digest
    return mod
