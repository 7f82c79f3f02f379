"""A user's own plant: plant.name=custom plant.target=MODULE or MODULE:ATTR.

The module (or its attribute ATTR) carries the plant contract of lbexp.core.plants.base: N, X0
and numba-jitted f(x, out), xd(t, out), xd_dot(t, out). MODULE is imported from the Python path,
with the working directory first, so a file my_plant.py beside the command is found.
"""

import hashlib
import importlib
import os
import sys

from numba.core.registry import CPUDispatcher

from ..core.plants.base import Plant
from ..errors import UserError

KEY = "plant.target"


def load(target):
    if not target:
        raise UserError("needs MODULE or MODULE:ATTR with plant.name=custom", KEY)
    mod_name, _, attr = target.partition(":")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        mod = importlib.import_module(mod_name)
        mod = _current(mod)
        obj = getattr(mod, attr) if attr else mod
    except (ImportError, AttributeError) as exc:
        raise UserError(f"cannot load {target}: {exc}", KEY) from None
    missing = [a for a in ("N", "X0", "f", "xd", "xd_dot") if not hasattr(obj, a)]
    if missing:
        raise UserError(f"{target} lacks {', '.join(missing)} (see lbexp/core/plants/base.py)", KEY)
    for fn in ("f", "xd", "xd_dot"):
        if not isinstance(getattr(obj, fn), CPUDispatcher):
            raise UserError(f"{target}.{fn} must be decorated with numba.njit for the compiled kernel", KEY)
    if getattr(obj, "ORDER", 1) != 1:
        raise UserError(f"{target}: ORDER = {obj.ORDER}, but a user plant is first order (x_dot = f(x) + u); "
                        "the second-order family is built in (plant=two_link)", KEY)
    if len(obj.X0) != obj.N:
        raise UserError(f"{target}: len(X0) = {len(obj.X0)} but N = {obj.N}", KEY)
    return Plant(f"custom:{target}", int(obj.N), tuple(float(v) for v in obj.X0), obj.f, obj.xd, obj.xd_dot)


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
