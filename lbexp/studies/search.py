"""The search space of `lbexp tune`: the Hydra Optuna sweeper's grammar (interval, tag(log, ...),
int(...), choice, range, a,b), parsed by Hydra's own override parser, mapped to Optuna's current
distribution classes as that sweeper maps them; points of the space as validated configs; the
checks of tune.* before anything runs. A key may index a list (`gains.gamma.0`), which Hydra's key
grammar does not allow, so only the value goes through Hydra's parser.
"""

import math

import numpy as np

from ..config.resolved import edit
from ..config.schema import allowed_of
from ..errors import UserError

SEARCH_FUNCTIONS = ("interval(", "tag(", "choice(", "range(", "int(", "float(", "shuffle(")
# the statistic of each name tune.statistic allows (its schema field's metadata)
STATISTICS = dict(zip(allowed_of("tune.statistic"), (np.median, np.mean, np.max)))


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


def point(base, params):
    """The resolved, validated config of one point of the search space about `base` (resolved)."""
    return edit(base, params)


def check(cfg, space):
    """One-line errors for the objectives and the search space, before anything runs (the other
    tune.* settings are validated with the config: config/validate.check_tune)."""
    from ..record.columns import MEASUREMENTS, METRICS
    t = cfg.tune
    allowed = [m for m in METRICS if m not in MEASUREMENTS + ("rhs_evals",)]   # what a controller achieves
    bad = [m for m in t.objectives if m not in allowed]
    if bad or not t.objectives:
        raise UserError(f"unknown metric {bad[0] if bad else None!r} (allowed: {', '.join(allowed)})", "tune.objectives")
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


