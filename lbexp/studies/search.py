"""The search space of `lbexp tune`: the Hydra Optuna sweeper's grammar (interval, tag(log, ...),
int(...), choice, range, a,b), parsed by Hydra's own override parser, mapped to Optuna's current
distribution classes as that sweeper maps them; points of the space as validated configs; the
checks of tune.* before anything runs. A key may index a list (`gains.gamma.0`), which Hydra's key
grammar does not allow, so only the value goes through Hydra's parser.
"""

import json
import math

import numpy as np

from ..config.normal import normal_form
from ..config.resolved import plain, resolve
from ..config.validate import validate
from ..errors import UserError

SEARCH_FUNCTIONS = ("interval(", "tag(", "choice(", "range(", "int(", "float(", "shuffle(")
STATISTICS = {"median": np.median, "mean": np.mean, "max": np.max}


def distribution(key, expr):
    """The Optuna distribution for one search expression (Hydra Optuna sweeper's grammar)."""
    import optuna.distributions as od

    from ..config.hydra_adapter import ChoiceSweep, HydraException, IntervalSweep, RangeSweep, parse_override
    try:
        o = parse_override(f"x={expr}")
    except HydraException as exc:
        raise UserError(f"cannot parse {expr!r}: {str(exc).splitlines()[0]}", key) from None
    if not o.is_sweep_override():
        raise UserError(f"{expr!r} is a value, not a distribution (interval(a,b), tag(log, interval(a,b)), "
                        f"int(interval(a,b)), choice(a,b,..), range(a,b,step))", key)
    v = o.value()
    if isinstance(v, IntervalSweep):
        lo, hi, log = v.start, v.end, "log" in v.tags
        if not lo < hi:
            raise UserError(f"{expr!r}: the interval is empty (needs low < high)", key)
        if log and lo <= 0:
            raise UserError(f"{expr!r}: a log interval needs low > 0", key)
        if isinstance(lo, int) and isinstance(hi, int):
            return od.IntDistribution(lo, hi, log=log)
        return od.FloatDistribution(float(lo), float(hi), log=log)
    if isinstance(v, RangeSweep):
        if v.step == 0:
            raise UserError(f"{expr!r}: a range's step must not be 0", key)
        if v.shuffle or any(isinstance(x, float) for x in (v.start, v.stop, v.step)):
            return od.CategoricalDistribution(list(o.sweep_iterator()))
        items = list(o.sweep_iterator())
        if not items:
            raise UserError(f"{expr!r}: the range is empty", key)
        return od.IntDistribution(int(items[0]), int(items[-1]), step=int(v.step))
    if isinstance(v, ChoiceSweep):
        items = list(o.sweep_iterator())
        if not all(isinstance(x, (str, int, float, bool, type(None))) for x in items):
            raise UserError(f"{expr!r}: a choice of plain values (numbers, strings, booleans, null)", key)
        return od.CategoricalDistribution(items)
    raise UserError(f"{expr!r} is not a distribution lbexp tune knows", key)


def is_search(arg):
    """Whether a command-line argument KEY=VALUE is a search expression (a sweep) rather than an override."""
    from ..config.hydra_adapter import HydraException, parse_override
    key, eq, value = arg.partition("=")
    if not eq or key.startswith(("+", "~")):
        return False
    if value.strip().startswith(SEARCH_FUNCTIONS):   # malformed, but meant as one: distribution() names it
        return True
    try:
        return parse_override(f"x={value}").is_sweep_override()
    except HydraException:
        return False


def set_key(cfg, key, value):
    """A copy of a plain config dict (resolved.plain) with the dotted `key` (list items by index:
    gains.gamma.0) set."""
    out = json.loads(json.dumps(cfg))
    node, parts = out, key.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise UserError(f"no item {part} in a list of {len(node)}", key)
            idx = int(part)
        elif isinstance(node, dict) and part in node:
            idx = part
        else:
            raise UserError("no such config key", key)
        if last:
            if isinstance(node[idx], (dict, list)):
                raise UserError("is a group, not a value", key)
            node[idx] = value
        else:
            node = node[idx]
    return out


def point(base, params):
    """The resolved, validated config of one point of the search space about `base` (resolved)."""
    cfg = plain(base)
    for k, v in params.items():
        cfg = set_key(cfg, k, v)
    cfg = resolve(normal_form(cfg))
    validate(cfg)
    return cfg


def check(cfg, space):
    """One-line errors for the tune.* settings and the search space, before anything runs."""
    from ..record.columns import MEASUREMENTS, METRICS
    t = cfg.tune
    for k in ("trials", "seeds", "heldout", "heartbeat"):
        if getattr(t, k) < 1:
            raise UserError(f"must be >= 1, got {getattr(t, k)}", f"tune.{k}")
    if t.seed_base < t.heldout:
        raise UserError(f"the tuning seeds {t.seed_base}.. must not overlap the held-out seeds "
                        f"0..{t.heldout - 1} (raise tune.seed_base or lower tune.heldout)", "tune.seed_base")
    if t.timeout is not None and not t.timeout > 0:
        raise UserError(f"must be > 0 seconds, got {t.timeout}", "tune.timeout")
    if t.statistic not in STATISTICS:
        raise UserError(f"unknown value {t.statistic!r} (allowed: {', '.join(STATISTICS)})", "tune.statistic")
    allowed = [m for m in METRICS if m not in MEASUREMENTS + ("rhs_evals",)]   # what a controller achieves
    bad = [m for m in t.objectives if m not in allowed]
    if bad or not t.objectives:
        raise UserError(f"unknown metric {bad[0] if bad else None!r} (allowed: {', '.join(allowed)})", "tune.objectives")
    twice = sorted({m for m in t.objectives if t.objectives.count(m) > 1})
    if twice:
        raise UserError(f"names {', '.join(twice)} more than once (each objective once)", "tune.objectives")
    if not space:
        raise UserError("nothing to search: give KEY=DISTRIBUTION, e.g. 'gains.ke=tag(log, interval(1, 100))'",
                        "tune.search")
    for k, d in space.items():      # both ends of every range must make a valid config
        ends = d.choices if hasattr(d, "choices") else (d.low, d.high)
        for v in ends:
            point(cfg, {k: v})


def space_of(cfg, cli_search, fixed=()):
    exprs = {k: v for k, v in {**cfg.tune.search, **cli_search}.items() if k not in fixed}
    return {k: distribution(k, str(v)) for k, v in exprs.items()}, exprs


# a chosen trial this close to a bound of its search range (a share of the range, on the log scale
# for a log range) is flagged: the search space, not the controller, may be deciding the verdict
BOUND_SHARE = 0.01


def at_bounds(space, params):
    """[(key, 'lower' | 'upper', value)] for the chosen params within BOUND_SHARE of a range's end."""
    out = []
    for k, v in params.items():
        d = space.get(k)
        if d is None or not hasattr(d, "low") or not isinstance(v, (int, float)):
            continue
        log = bool(getattr(d, "log", False))
        f = (lambda z: math.log(z)) if log else (lambda z: z)
        span = f(d.high) - f(d.low)
        if span <= 0:
            continue
        if (f(v) - f(d.low)) / span < BOUND_SHARE:
            out.append((k, "lower", v))
        elif (f(d.high) - f(v)) / span < BOUND_SHARE:
            out.append((k, "upper", v))
    return out


