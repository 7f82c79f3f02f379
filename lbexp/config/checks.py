"""The value checks every config module shares: each raises UserError naming its key."""

import math

from ..core import integrate
from ..errors import UserError


def finite(key, v, lo=None, strict=True, allow_inf=False):
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) \
            or (math.isinf(v) and not allow_inf):
        raise UserError(f"must be a {'finite ' if not allow_inf else ''}number, got {v!r}", key)
    if lo is not None and (v <= lo if strict else v < lo):
        raise UserError(f"must be {'>' if strict else '>='} {lo}, got {v!r}", key)


def choice(key, v, allowed=None):
    """UserError unless `v` is one of `allowed`, by default the key's own in the schema
    (schema.allowed: the field's metadata)."""
    if allowed is None:
        from .schema import allowed_of
        allowed = allowed_of(key)
    if v not in allowed:
        raise UserError(f"unknown value {v!r} (allowed: {', '.join(allowed)})", key)


def steps(key, duration, dt):
    try:
        integrate.steps_for(duration, dt, key)
    except ValueError as exc:
        raise UserError(str(exc).split(" = ", 1)[1], key) from None
