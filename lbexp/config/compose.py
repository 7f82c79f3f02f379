"""Compose resolved configs from override strings with Hydra's compose API.

A Hydra composition of this config costs a large part of a second (`bench.py overhead`), so
callers compose once per grid point; a seed is applied afterwards by resolved.edit (it touches nothing Hydra resolves).
"""

import contextlib
import os
import re

import yaml

from ..errors import UserError
from . import aliases, conf_dir, schema
from .hydra_adapter import ERRORS, GlobalHydra, OmegaConf, OmegaConfBaseException, initialize_config_dir
from .hydra_adapter import compose as hydra_compose
from .hydra_adapter import group_options as hydra_group_options
from .normal import normal_form
from .resolved import resolve

CONFIG_NAME = "config"


# group options found in the current hydra_context: asking Hydra builds a config repository each
# time (about a third of a composition), and a sweep asks for every grid point
_known_options = {}


@contextlib.contextmanager
def hydra_context(config_dir=None):
    """Initialise Hydra on the packaged configs, plus a user's `config_dir` searched first."""
    schema.register()
    GlobalHydra.instance().clear()
    if config_dir is not None and not os.path.isdir(config_dir):
        raise UserError(f"not a directory: {config_dir}", key="--config-dir")
    _known_options.clear()
    try:
        with initialize_config_dir(config_dir=conf_dir(), version_base=None, job_name="lbexp"):
            yield
    finally:
        _known_options.clear()
        GlobalHydra.instance().clear()


def _searchpath(config_dir):
    return [f"hydra.searchpath=[file://{os.path.abspath(config_dir)}]"] if config_dir else []


# `optional` in config.yaml's defaults: Hydra skips an option of these that does not exist, so
# a misspelt variant would silently run the default configuration; lbexp checks them itself.
OPTIONAL_GROUPS = ("variant", "experiment")


def group_options(group, config_dir=None):
    """The options of a config group: the packaged ones and a --config-dir's (schemas are not options)."""
    key = (group, config_dir)
    if key not in _known_options:
        names = set(hydra_group_options(group))
        if config_dir and os.path.isdir(os.path.join(config_dir, group)):
            names |= {f[:-5] for f in os.listdir(os.path.join(config_dir, group)) if f.endswith(".yaml")}
        _known_options[key] = sorted(n for n in names if not schema.is_schema(n))
    return list(_known_options[key])


def _check_optional_groups(overrides, config_dir):
    for o in overrides:
        key, eq, value = o.lstrip("+~").partition("=")
        if key not in OPTIONAL_GROUPS or not eq:
            continue
        if value == "null":
            raise UserError("leave it out to run without one", key)
        if value not in group_options(key, config_dir):
            raise UserError(f"no option {value!r} (allowed: {', '.join(group_options(key, config_dir))})", key)


# an integer literal of 309 digits or more: OmegaConf raises a bare OverflowError converting one
# beyond 1.8e308 to a float field (a smaller one is the validators' to judge, by the key's rules)
_LONG_INT = re.compile(r"(?<![\w.])[-+]?\d{309,}(?![\w.])")


def check_numbers(overrides):
    """UserError naming the key of the first override holding an integer beyond a float's range,
    before Hydra meets it."""
    for ov in overrides:
        key, eq, value = str(ov).partition("=")
        if not eq:
            continue
        for tok in _LONG_INT.findall(value):
            try:
                float(int(tok))
            except OverflowError:
                raise UserError(f"{tok[:12]}... ({len(tok.lstrip('+-'))} digits) is beyond a number's range "
                                "(1.8e308)", key.lstrip("+~").strip()) from None


def compose_raw(overrides, config_dir=None, with_hydra=False):
    """OmegaConf config for `overrides` inside an active hydra_context, errors as UserError."""
    check_numbers(overrides)
    _check_optional_groups(overrides, config_dir)
    try:
        return hydra_compose(CONFIG_NAME, overrides=list(overrides) + _searchpath(config_dir),
                             return_hydra_config=with_hydra)
    except yaml.YAMLError as exc:      # a config file (the user's, usually) that is not YAML
        raise UserError(_yaml_error(exc)) from None
    except (*ERRORS, ValueError) as exc:
        raise UserError(one_line(exc)) from None


def _yaml_error(exc):
    mark = getattr(exc, "problem_mark", None)
    if mark is None:
        return f"a config file is not valid YAML: {one_line(exc)}"
    return f"{mark.name}: not valid YAML at line {mark.line + 1}, column {mark.column + 1}: {exc.problem}"


def to_dict(cfg):
    """Plain resolved dict of everything but the hydra node (whose run-time fields are unset here),
    in its normal form (normal.normal_form: keys that change nothing reset to their defaults)."""
    try:
        out = {k: OmegaConf.to_container(cfg[k], resolve=True) if OmegaConf.is_config(cfg[k]) else cfg[k]
               for k in cfg if k != "hydra"}
    except OmegaConfBaseException as exc:
        raise UserError(one_line(exc)) from None
    return normal_form(out)


def typed(cfg):
    """The resolved config (schema.Config, frozen) of a composed OmegaConf config; not yet validated."""
    return resolve(to_dict(cfg))


def compose(overrides=(), config_dir=None):
    """The resolved, validated config (a frozen schema.Config) for a list of Hydra override strings.

    >>> cfg = compose(["dropout=none", "horizon=1"])

    A composition is remembered (`composed`), and a plain `seed=N` is set on it afterwards, as a
    sweep sets each seed; validation runs every time (it reads files and the memory free now)."""
    # validation needs the core (numba): imported when a config is composed, not with this module
    from .resolved import edit
    from .validate import validate
    overrides = aliases.rewrite(overrides)
    rest, seed = _split_seed(overrides)
    cfg = composed(rest, config_dir)
    if seed is not None:
        cfg = edit(cfg, {"seed": seed}, check=False)
    validate(cfg)
    return cfg


# A Hydra composition costs a large part of a second; a config is frozen, so one composition serves
# every later call with the same overrides. Keyed on the overrides and on every config file's size
# and mtime (the packaged conf/ and a --config-dir), so an edited file composes afresh.
_COMPOSED, COMPOSED_MAX = {}, 256
_SEED = re.compile(r"seed=(\d{1,19})")


def _split_seed(overrides):
    """(the overrides but a plain `seed=N`, N or None): Hydra only sets the key, which edit does
    the same; anything else (two seeds, `+seed=`, a word) is left for Hydra and validation."""
    seeds = [i for i, o in enumerate(overrides) if str(o).startswith("seed=")]
    m = _SEED.fullmatch(str(overrides[seeds[0]])) if len(seeds) == 1 else None
    if m is None:
        return list(overrides), None
    return [o for i, o in enumerate(overrides) if i != seeds[0]], int(m.group(1))


def _stamp(config_dir):
    out = []
    for root in (conf_dir(), config_dir):
        if root is None:
            continue
        for dirpath, _, names in os.walk(root):
            for name in names:
                if name.endswith(".yaml"):
                    st = os.stat(os.path.join(dirpath, name))
                    out.append((dirpath, name, st.st_size, st.st_mtime_ns))
    return tuple(sorted(out))


def composed(overrides, config_dir=None):
    """The resolved config of `overrides` (after aliases), not validated: composed by Hydra once
    per set of overrides and config files, then remembered."""
    key = (tuple(str(o) for o in overrides), None if config_dir is None else str(config_dir), _stamp(config_dir))
    if key not in _COMPOSED:
        with hydra_context(config_dir):
            cfg = typed(compose_raw(list(overrides), config_dir))
        if len(_COMPOSED) >= COMPOSED_MAX:
            _COMPOSED.pop(next(iter(_COMPOSED)))
        _COMPOSED[key] = cfg
    return _COMPOSED[key]


def one_line(exc):
    """Hydra's and OmegaConf's messages span lines and carry object dumps; keep what names the problem."""
    msg = str(exc)
    missing = re.search(r"Could not find '([\w.-]+)/([^']*)'", msg)
    if missing:                         # a group option that does not exist: name the group and its options
        opts = [o for o in _options([line.strip() for line in msg.splitlines()]).split(", ")
                if o and not schema.is_schema(o)]
        return f"{missing.group(1)}: no option {missing.group(2)!r} (allowed: {', '.join(opts)})"
    cause = exc.__cause__ or exc.__context__
    if cause is not None and str(cause) and str(cause) not in msg:
        msg = f"{msg} {cause}"
    lines = [line.strip() for line in msg.splitlines() if line.strip()]
    keep = [line for line in lines if not re.match(r"^(full_key|object_type|reference_type|Available options|"
                                                  r"Use '|Traceback|In '|Key '.*' not in)", line)]
    extra = [line for line in lines if line.startswith(("Key '", "Available options"))]
    text = " ".join(keep[:2] + extra[:1])
    opts = _options(lines)
    if opts:
        text += f" (allowed: {opts})"
    return re.sub(r"\s+", " ", text)


def _options(lines):
    """'Available options: a, b' as printed by Hydra over several lines."""
    for i, line in enumerate(lines):
        if line.startswith("Available options"):
            return ", ".join(x for x in lines[i + 1:] if re.match(r"^[\w.-]+$", x))
    return ""
