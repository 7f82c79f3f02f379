"""Built-in plants, by config name (`plant.name`).

Adding one: a module here with the contract of base.py, conf/plant/NAME.yaml, an entry in
MODULES and a branch in each dispatcher below. The compiled kernel calls plants through these
dispatchers by integer code, because numba's on-disk cache cannot key a kernel on function
arguments (each process would compile afresh); for the same reason the three dispatchers are
written out rather than made by one factory (a closure over dispatchers is not cached either).
"""

from numba import njit

from . import five_state, paper, second
from .base import Plant, from_module

MODULES = {"paper": paper, "second": second, "five_state": five_state}   # order = integer code
BUILTIN = tuple(MODULES)
# The authors' deviations in x_d's derivative (deviation.xd5_dot, deviation.xd1_dot_sign): a built-in
# plant with the authors' xd_dot, by internal name, coded after the built-in plants
DEVIATED = {"five_state+xd5_dot": (five_state, five_state.xd_dot_authors),
            "second+xd1_dot_sign": (second, second.xd_dot_authors)}
CODES = BUILTIN + tuple(DEVIATED)


def get(name, deviation=None):
    """The built-in Plant called `name` (KeyError if there is none); `deviation` one of DEVIATED's
    suffixes (xd5_dot, xd1_dot_sign) for the authors' x_d derivative."""
    if deviation:
        key = f"{name}+{deviation}"
        module, xdd = DEVIATED[key]
        return Plant(key, module.N, tuple(module.X0), module.f, module.xd, xdd)
    return from_module(name, MODULES[name])


def code(plant):
    """Integer code of a built-in plant for the kernel; -1 for a user plant."""
    return CODES.index(plant.name) if plant.name in CODES else -1


@njit(cache=True, inline="always")
def f(plant_code, x, out):
    if plant_code == 0:
        paper.f(x, out)
    elif plant_code == 1 or plant_code == 4:
        second.f(x, out)
    else:
        five_state.f(x, out)


@njit(cache=True, inline="always")
def xd(plant_code, t, out):
    if plant_code == 0:
        paper.xd(t, out)
    elif plant_code == 1 or plant_code == 4:
        second.xd(t, out)
    else:
        five_state.xd(t, out)


@njit(cache=True, inline="always")
def xd_dot(plant_code, t, out):
    if plant_code == 0:
        paper.xd_dot(t, out)
    elif plant_code == 1:
        second.xd_dot(t, out)
    elif plant_code == 2:
        five_state.xd_dot(t, out)
    elif plant_code == 3:
        five_state.xd_dot_authors(t, out)
    else:
        second.xd_dot_authors(t, out)
