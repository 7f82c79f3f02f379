"""A user plant's functions compiled again with numba's bounds checks, for the compiled loop.

Why: compiled code does not check an index, so a plant that writes past `out` at some state the
trial (config/user_plant.py) never visits corrupts memory, and kills a single run with a signal
and no message. Checked, the write is an IndexError inside the loop: the plant's entry point
returns 1 (codegen.plant_entry), the loop raises calls.PlantError, and the host replays the call
in plain Python for the user's own exception. The run fails as any raising plant does: one line,
a failure record, in a single run as in a sweep.

The checks change no arithmetic (an index test before each access), so a plant that stays in
bounds gives the same bits. They cover the three functions and every jitted function they call by
a global name, recursively; a function reached another way (an attribute of a module, a closure)
keeps its own flags.
"""

import types

from numba import njit
from numba.core.registry import CPUDispatcher


def checked(fn, _seen=None):
    """`fn` (a numba dispatcher) compiled again with boundscheck=True and its other options kept;
    the jitted functions it calls by global name are replaced by checked copies too."""
    seen = {} if _seen is None else _seen
    if id(fn) in seen:
        return seen[id(fn)]
    opts = {k: v for k, v in fn.targetoptions.items() if k != "nopython"}
    names = dict(fn.py_func.__globals__)
    # numba's cache index is keyed on the bytecode and signature, not on flags: a cached copy
    # would load (or overwrite) the unchecked code, so the checked copy is never cached itself
    # (the plant's entry point that calls it is, with this code inside)
    out = njit(**{**opts, "boundscheck": True})(_rebound(fn.py_func, names))
    seen[id(fn)] = out          # before its callees: a recursive call finds it
    _check_callees(fn.py_func, names, seen)
    return out


def in_python(fn):
    """`fn`'s plain Python (numpy checks each of its indexes), calling checked copies of the jitted
    functions it names: what the host replays a failed call with (host._run_plant), where the
    compiled helpers would write past an array unchecked."""
    py = getattr(fn, "py_func", fn)
    names = dict(py.__globals__)
    _check_callees(py, names, {})
    return _rebound(py, names)


def _rebound(py, names):
    """The function `py` looking its globals up in `names`."""
    return types.FunctionType(py.__code__, names, py.__name__, py.__defaults__, py.__closure__)


def _check_callees(py, names, seen):
    for name in _global_names(py.__code__):
        value = names.get(name)
        if isinstance(value, CPUDispatcher):
            names[name] = checked(value, seen)


def _global_names(code):
    """Every name `code` and the code objects nested in it look up."""
    out = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            out |= _global_names(const)
    return out
