"""Built-in plants, by config name (`plant.name`).

Adding one: a module here with the contract of base.py, conf/plant/NAME.yaml, an entry in
MODULES and a branch in each dispatcher below (a second-order plant in mass and mass_inv too). The compiled kernel calls plants through these
dispatchers by integer code, because numba's on-disk cache cannot key a kernel on function
arguments (each process would compile afresh); for the same reason the three dispatchers are
written out rather than made by one factory (a closure over dispatchers is not cached either).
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
# the integer codes the dispatchers branch on (numba freezes module globals at compile time)
PAPER, SECOND, FIVE, TWO_LINK, RESNET10, FIVE_XD5, SECOND_XD1, TWO_LINK_DRIFT = range(len(CODES))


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


@njit(cache=True, inline="always")
def f(plant_code, x, out):
    if plant_code == PAPER:
        paper.f(x, out)
    elif plant_code == SECOND or plant_code == SECOND_XD1:
        second.f(x, out)
    elif plant_code == FIVE or plant_code == FIVE_XD5:
        five_state.f(x, out)
    elif plant_code == TWO_LINK:
        two_link.f(x, out)
    elif plant_code == RESNET10:
        resnet10.f(x, out)
    else:
        two_link.f_authors(x, out)


@njit(cache=True, inline="always")
def xd(plant_code, t, out):
    if plant_code == PAPER:
        paper.xd(t, out)
    elif plant_code == SECOND or plant_code == SECOND_XD1:
        second.xd(t, out)
    elif plant_code == FIVE or plant_code == FIVE_XD5:
        five_state.xd(t, out)
    elif plant_code == RESNET10:
        resnet10.xd(t, out)
    else:
        two_link.xd(t, out)


@njit(cache=True, inline="always")
def xd_dot(plant_code, t, out):
    if plant_code == PAPER:
        paper.xd_dot(t, out)
    elif plant_code == SECOND:
        second.xd_dot(t, out)
    elif plant_code == FIVE:
        five_state.xd_dot(t, out)
    elif plant_code == FIVE_XD5:
        five_state.xd_dot_authors(t, out)
    elif plant_code == SECOND_XD1:
        second.xd_dot_authors(t, out)
    elif plant_code == RESNET10:
        resnet10.xd_dot(t, out)
    else:
        two_link.xd_dot(t, out)


@njit(cache=True)
def mass(plant_code, x, v, out):
    """M(q) v of a second-order plant (the two-link arm is the only one)."""
    two_link.mass(x, v, out)


@njit(cache=True)
def mass_inv(plant_code, x, tau, out):
    two_link.mass_inv(x, tau, out)


@njit(cache=True)
def f_with(plant_code, x, prm, out):
    """f of a plant with parameters, for the parameters prm (disturbance.uncertainty)."""
    if plant_code == TWO_LINK_DRIFT:
        two_link.f_authors_with(x, prm, out)
    else:
        two_link.f_with(x, prm, out)


@njit(cache=True)
def mass_inv_with(plant_code, x, prm, tau, out):
    two_link.mass_inv_with(x, prm, tau, out)
