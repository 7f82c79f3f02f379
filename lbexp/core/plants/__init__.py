"""Built-in plants, by config name (`plant.name`).

Adding one: a module here with the contract of base.py, conf/plant/NAME.yaml and an entry in
MODULES; then `python -m tests.docgen` writes its branches into the dispatchers below, which are
generated from MODULES and DEVIATED (dispatch_source; tests/test_docs.py fails when they are
stale). The compiled kernel calls plants through these dispatchers by integer code, because
numba's on-disk cache cannot key a kernel on function arguments (each process would compile
afresh); for the same reason they are written out in this file rather than made by a factory at
import (a closure over dispatchers is not cached, nor is a function without a file).
"""

import dataclasses

from numba import njit

from . import five_state, paper, resnet10, second, two_link
from .base import from_module

MODULES = {"paper": paper, "second": second, "five_state": five_state, "two_link": two_link, "resnet10": resnet10}   # order = integer code
BUILTIN = tuple(MODULES)
SECOND_ORDER = tuple(name for name, mod in MODULES.items() if getattr(mod, "ORDER", 1) == 2)
# The authors' deviations (deviation.xd5_dot, deviation.xd1_dot_sign, deviation.drift_without_minv):
# a built-in plant with one function of the authors' code, by internal name, coded after the built-in
# plants: name -> (module, the Plant fields replaced by the authors' functions)
DEVIATED = {"five_state+xd5_dot": (five_state, {"xd_dot": five_state.xd_dot_authors}),
            "second+xd1_dot_sign": (second, {"xd_dot": second.xd_dot_authors}),
            "two_link+drift_without_minv": (two_link, {"f": two_link.f_authors, "f_with": two_link.f_authors_with})}
CODES = BUILTIN + tuple(DEVIATED)


def get(name, deviation=None):
    """The built-in Plant called `name` (KeyError if there is none); `deviation` one of DEVIATED's
    suffixes for the authors' version of one of its functions."""
    if deviation:
        key = f"{name}+{deviation}"
        module, fields = DEVIATED[key]
        return dataclasses.replace(from_module(key, module), **fields)
    return from_module(name, MODULES[name])


def code(plant):
    """Integer code of a built-in plant for the kernel; -1 for a user plant."""
    return CODES.index(plant.name) if plant.name in CODES else -1


# each dispatcher: its arguments after plant_code, the plant function's name, whether it is inlined
# (the per-step calls of every loop), and its docstring
DISPATCHERS = {"f": ("x, out", True, None), "xd": ("t, out", True, None), "xd_dot": ("t, out", True, None),
               "mass": ("x, v, out", False, "M(q) v of a second-order plant."),
               "mass_inv": ("x, tau, out", False, "M(q)^-1 tau of a second-order plant."),
               "f_with": ("x, prm, out", False, "f of a plant with parameters, for the parameters prm "
                                                "(disturbance.uncertainty)."),
               "mass_inv_with": ("x, prm, tau, out", False, "M(q)^-1 tau for the parameters prm.")}


def _implementation(code_name, fn):
    """(module name, function name) of plant code `code_name`'s `fn`, or None where it has none."""
    if code_name in DEVIATED:
        module, fields = DEVIATED[code_name]
        if fn in fields:
            return module.__name__.rsplit(".", 1)[1], fields[fn].py_func.__name__
    else:
        module = MODULES[code_name]
    return (module.__name__.rsplit(".", 1)[1], fn) if hasattr(module, fn) else None


def dispatch_source():
    """The dispatchers' source, one per DISPATCHERS entry: a branch per implementation, in code
    order, the codes that share one joined, the last the else (a code without the function never
    reaches it: the loops call mass and the *_with functions for second-order plants only)."""
    out = []
    for fn, (args, inline, doc) in DISPATCHERS.items():
        groups = {}
        for c, name in enumerate(CODES):
            impl = _implementation(name, fn)
            if impl is not None:
                groups.setdefault(impl, []).append((c, name))
        out += ["", "", '@njit(cache=True, inline="always")' if inline else "@njit(cache=True)",
                f"def {fn}(plant_code, {args}):"]
        if doc:
            out.append(f'    """{doc}"""')
        items = list(groups.items())
        for k, ((module, name), codes) in enumerate(items):
            call = f"{module}.{name}({args})"
            if len(items) == 1:
                out.append(f"    {call}")
                break
            cond = " or ".join(f"plant_code == {c}" for c, _ in codes)
            names = ", ".join(n for _, n in codes)
            head_ = "    else:" if k == len(items) - 1 else f"    {'if' if k == 0 else 'elif'} {cond}:"
            out += [head_ + (f"  # {names}" if k == len(items) - 1 else f"  # {names}"), f"        {call}"]
    return "\n".join(out[2:])


# <!-- generated: dispatch -->
@njit(cache=True, inline="always")
def f(plant_code, x, out):
    if plant_code == 0:  # paper
        paper.f(x, out)
    elif plant_code == 1 or plant_code == 6:  # second, second+xd1_dot_sign
        second.f(x, out)
    elif plant_code == 2 or plant_code == 5:  # five_state, five_state+xd5_dot
        five_state.f(x, out)
    elif plant_code == 3:  # two_link
        two_link.f(x, out)
    elif plant_code == 4:  # resnet10
        resnet10.f(x, out)
    else:  # two_link+drift_without_minv
        two_link.f_authors(x, out)


@njit(cache=True, inline="always")
def xd(plant_code, t, out):
    if plant_code == 0:  # paper
        paper.xd(t, out)
    elif plant_code == 1 or plant_code == 6:  # second, second+xd1_dot_sign
        second.xd(t, out)
    elif plant_code == 2 or plant_code == 5:  # five_state, five_state+xd5_dot
        five_state.xd(t, out)
    elif plant_code == 3 or plant_code == 7:  # two_link, two_link+drift_without_minv
        two_link.xd(t, out)
    else:  # resnet10
        resnet10.xd(t, out)


@njit(cache=True, inline="always")
def xd_dot(plant_code, t, out):
    if plant_code == 0:  # paper
        paper.xd_dot(t, out)
    elif plant_code == 1:  # second
        second.xd_dot(t, out)
    elif plant_code == 2:  # five_state
        five_state.xd_dot(t, out)
    elif plant_code == 3 or plant_code == 7:  # two_link, two_link+drift_without_minv
        two_link.xd_dot(t, out)
    elif plant_code == 4:  # resnet10
        resnet10.xd_dot(t, out)
    elif plant_code == 5:  # five_state+xd5_dot
        five_state.xd_dot_authors(t, out)
    else:  # second+xd1_dot_sign
        second.xd_dot_authors(t, out)


@njit(cache=True)
def mass(plant_code, x, v, out):
    """M(q) v of a second-order plant."""
    two_link.mass(x, v, out)


@njit(cache=True)
def mass_inv(plant_code, x, tau, out):
    """M(q)^-1 tau of a second-order plant."""
    two_link.mass_inv(x, tau, out)


@njit(cache=True)
def f_with(plant_code, x, prm, out):
    """f of a plant with parameters, for the parameters prm (disturbance.uncertainty)."""
    if plant_code == 3:  # two_link
        two_link.f_with(x, prm, out)
    else:  # two_link+drift_without_minv
        two_link.f_authors_with(x, prm, out)


@njit(cache=True)
def mass_inv_with(plant_code, x, prm, tau, out):
    """M(q)^-1 tau for the parameters prm."""
    two_link.mass_inv_with(x, prm, tau, out)
# <!-- end: dispatch -->
