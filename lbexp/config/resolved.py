"""The resolved config: an instance of the schema's frozen dataclasses (config/schema.py).

Composition and validation make it once (config/compose.py); everything below reads it by
attribute, and nothing can change it: its lists are tuples and its mappings FrozenDicts. A sweep's
seed, a study's labels and a search's point make another by `edit`, which validates it. `plain`
gives back the nested dict of JSON values that the run id hashes and the store writes, equal to
the dict it was made from.

No Hydra here: the workers, the store and the reports import it.
"""

import dataclasses

from ..errors import UserError
from .schema import Config, group_of


class FrozenDict(dict):
    """A dict that refuses every change (a resolved config's tune.search and the like); it pickles
    and hashes, and json writes it as the dict it is."""
    __slots__ = ()

    def _refuse(self, *args, **kwargs):
        raise TypeError("a resolved config is frozen: make another with lbexp.config.resolved.edit")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = __ior__ = _refuse

    def __reduce__(self):
        return FrozenDict, (dict(self),)

    def __hash__(self):             # so that a resolved config hashes, as a frozen value should
        return hash(frozenset(self.items()))


def _freeze(value):
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, dict):
        return FrozenDict({k: _freeze(v) for k, v in value.items()})
    return value


def _thaw(value):
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    if isinstance(value, dict):
        return {k: _thaw(v) for k, v in value.items()}
    return value


def resolve(cfg, node=Config, prefix=""):
    """The `node` instance (Config by default) of a nested dict holding every key of the schema and
    no other (a composed config, or a stored one after schema.fill). UserError names a key that
    is unknown (one added with +key=... would be hashed into the run id and read by nothing) or
    missing, or a group that is not a mapping."""
    if not isinstance(cfg, dict):
        raise UserError("not a mapping of config keys", prefix.rstrip(".") or None)
    names = [f.name for f in dataclasses.fields(node)]
    for k in cfg:
        if k not in names:
            raise UserError(f"not a config key (keys here: {', '.join(names)})", prefix + str(k))
    values = {}
    for f in dataclasses.fields(node):
        if f.name not in cfg:
            raise UserError("missing from the config", prefix + f.name)
        sub = group_of(f)
        v = cfg[f.name]
        values[f.name] = resolve(v, sub, f"{prefix}{f.name}.") if sub is not None else _freeze(v)
    return node(**values)


def require(cfg, who):
    """TypeError unless `cfg` is a resolved config: a dict would pass by every check of its keys,
    and be hashed and stored as it came."""
    if not isinstance(cfg, Config):
        raise TypeError(f"{who} takes a resolved config (lbexp.config.schema.Config), not {type(cfg).__name__}")


def plain(cfg):
    """The nested dict of a resolved config (or of one of its groups), in the schema's order,
    lists as lists: what the run id hashes and the store writes."""
    out = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        out[f.name] = plain(v) if dataclasses.is_dataclass(v) else _thaw(v)
    return out


def edit(cfg, changes, check=True):
    """Another resolved config: `cfg` with the dotted keys of `changes` set ({"gains.gamma.0": 2.0,
    "seed": 3}; a list's item by its index), put in normal form, resolved and, unless check=False,
    validated: the one way lbexp changes a config (compose makes the first from Hydra overrides).

    `cfg` is valid (compose's or edit's): a change of keys whose checks read nothing else (the seed,
    the labels: validate.ALONE) runs those checks only, as a sweep edits the seed of every run.
    check=False sets the keys and does nothing more (no normal form, no validation): for a test
    that builds a config composition would never make."""
    from .normal import normal_form
    require(cfg, "edit")
    out = plain(cfg)            # a fresh nested dict: set in place
    for key, value in changes.items():
        _set(out, str(key), _thaw(value))
    if not check:
        return resolve(out)
    from .validate import check_edit
    new = resolve(normal_form(out))
    check_edit(new, list(changes))
    return new


def _set(out, key, value):
    """Set the dotted `key` of the plain config dict `out`: UserError naming a key that is not one,
    a list item past its end, or a group where a value belongs."""
    node, parts = out, key.split(".")
    for i, part in enumerate(parts):
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise UserError(f"no item {part} in a list of {len(node)}", key)
            idx = int(part)
        elif isinstance(node, dict) and part in node:
            idx = part
        else:
            raise UserError("no such config key", key)
        if i == len(parts) - 1:
            if isinstance(node[idx], (dict, list)) and not isinstance(value, type(node[idx])):
                raise UserError("is a group, not a value", key)
            node[idx] = value
        else:
            node = node[idx]
