"""A user's own plant, named by plant.target = 'module:attr' (attr: an object or module with the
plant contract of lbexp.core.plants.base: N, X0 and jitted f, xd, xd_dot)."""

import importlib

from numba.core.registry import CPUDispatcher

from ..core.plants.base import Plant
from ..errors import UserError

KEY = "plant.target"


def load(target):
    if not target or ":" not in target:
        raise UserError(f"must be 'module:attr' with plant.name=custom, got {target!r}", KEY)
    mod_name, attr = target.split(":", 1)
    try:
        obj = getattr(importlib.import_module(mod_name), attr)
    except (ImportError, AttributeError) as exc:
        raise UserError(f"cannot load {target}: {exc}", KEY) from None
    missing = [a for a in ("N", "X0", "f", "xd", "xd_dot") if not hasattr(obj, a)]
    if missing:
        raise UserError(f"{target} lacks {', '.join(missing)} (see lbexp/core/plants/base.py)", KEY)
    for fn in ("f", "xd", "xd_dot"):
        if not isinstance(getattr(obj, fn), CPUDispatcher):
            raise UserError(f"{target}.{fn} must be decorated with numba.njit for the compiled kernel", KEY)
    if len(obj.X0) != obj.N:
        raise UserError(f"{target}: len(X0) = {len(obj.X0)} but N = {obj.N}", KEY)
    return Plant(f"custom:{target}", int(obj.N), tuple(float(v) for v in obj.X0), obj.f, obj.xd, obj.xd_dot)
