"""The Python API for notebooks: compose a config, run it, get metrics and trajectories. No store.

It checks what it is given exactly as the command line does: `edit` validates the config it makes,
and `simulate` validates whatever config it is handed (a dataclasses.replace of one, say), so a plant.x0 of the wrong length
is the CLI's one-line error, not a state array read past its end; a string where a list of
overrides belongs, or a dict where a config belongs, is one clear TypeError.
"""

from .config.compose import compose as _compose
from .config.resolved import edit, require  # noqa: F401
from .execution.simulate import Result
from .execution.simulate import simulate as _simulate
from .record.identity import run_id  # noqa: F401

__all__ = ["compose", "edit", "simulate", "run_id", "Result"]


def compose(overrides=(), config_dir=None):
    """The resolved, validated config for a list of Hydra override strings:
    compose(["dropout=none", "horizon=1"])."""
    if isinstance(overrides, (str, bytes)):
        raise TypeError(f"compose takes a list of override strings, not a string: compose([{overrides!r}])")
    return _compose(overrides, config_dir)


def simulate(cfg, p=None, file_digests=None):
    """Run a resolved config (compose's or edit's), validated first as `lbexp run`
    validates it; never raises on divergence (status 'diverged')."""
    from .config.validate import validate
    require(cfg, "simulate")
    validate(cfg)
    return _simulate(cfg, p, file_digests)
