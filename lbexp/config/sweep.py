"""Sweep expansion with Hydra's override grammar: comma lists, range(), choice(), glob().

The grid is the cartesian product of the swept keys (an experiment may add its own through
hydra.sweeper.params; command-line values win). Every grid point is composed once; seeds are
applied to the composed config afterwards, since a composition is costly (see compose.py) and a seed
changes nothing Hydra resolves.
"""

from collections import OrderedDict

from ..errors import UserError
from . import aliases, schema
from .compose import compose_raw, composed, hydra_context, one_line, typed
from .hydra_adapter import HydraException, OmegaConf, parser, split_arguments
from .resolved import edit
from .validate import validate


def _parse(parser, overrides):
    try:
        return parser.parse_overrides(list(overrides))
    except HydraException as exc:
        raise UserError(f"bad sweep expression: {one_line(exc)}") from None


def grid(overrides, config_dir=None):
    """(list of override lists, the config of the plain overrides, those overrides) for a sweep."""
    with hydra_context(config_dir):
        ps = parser()
        parsed = _parse(ps, overrides)
        plain = [o.input_line for o in parsed if not o.is_sweep_override()]
        hcfg = compose_raw(plain, config_dir, with_hydra=True)
        node = hcfg.hydra.sweeper.get("params")
        params = OmegaConf.to_container(node, resolve=False) if node else {}
        base = typed(hcfg)
        parsed = _parse(ps, [f"{k}={v}" for k, v in params.items()] + list(overrides))
        try:
            points = split_arguments(parsed)
        except HydraException as exc:
            raise UserError(f"bad sweep expression: {one_line(exc)}") from None
        except ValueError as exc:       # Python's own refusal of a sweep's values: range(0,10,0)
            bad = next((o for o in parsed if o.is_sweep_override() and "range" in o.input_line), None)
            raise UserError(f"bad sweep expression {bad.input_line if bad else ''!r}: {exc}",
                            bad.get_key_element() if bad else None) from None
    # glob() also matches the schema nodes registered in each group's ConfigStore; they are not options
    points = [pt for pt in points if not any(schema.is_schema(o) for o in pt)]
    for o in parsed:
        if o.is_sweep_override() and not list(o.sweep_string_iterator()):
            raise UserError(f"the sweep {o.input_line!r} has no values", o.get_key_element())
    return points, base, plain


def expand(overrides, config_dir=None, max_jobs=None, force_size=False):
    """Every job of a sweep as (resolved config, override list), validated, in grid order.

    Raises UserError before anything runs: bad expression, unknown key, empty sweep, a grid
    larger than runner.max_jobs without force_size.
    """
    points, base, plain = grid(aliases.rewrite(overrides), config_dir)
    limit = max_jobs if max_jobs is not None else base.runner.max_jobs
    if not points:
        raise UserError("the sweep has no jobs")
    if len(points) > limit and not force_size:
        raise UserError(f"the sweep has {len(points)} jobs, more than runner.max_jobs = {limit} "
                        "(pass --yes or raise runner.max_jobs)", "runner.max_jobs")
    groups = OrderedDict()
    for ov in points:
        seeds = [o.split("=", 1)[1] for o in ov if o.split("=", 1)[0] == "seed"]
        rest = tuple(o for o in ov if o.split("=", 1)[0] != "seed")
        groups.setdefault(rest, []).append((seeds[-1] if seeds else None, ov))
    jobs = []
    for rest, members in groups.items():
        # a sweep over seeds alone has one grid point, the plain overrides grid() composed
        cfg = base if list(rest) == plain else composed(list(rest), config_dir)
        validate(cfg)
        # each seed by edit: the seed's own checks (nothing else validate reads depends on it)
        jobs += [(cfg if seed is None else edit(cfg, {"seed": _seed(seed)}), ov) for seed, ov in members]
    return jobs


def _seed(text):
    try:
        return int(text)
    except ValueError:
        raise UserError(f"must be an integer, got {text!r}", "seed") from None
