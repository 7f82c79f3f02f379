"""Built-in plants, by config name (`plant.name`). Adding one: a module here plus conf/plant/NAME.yaml."""

import importlib

from .base import Plant, from_module

BUILTIN = ("paper", "second", "five_state")


def get(name):
    """The Plant called `name`: a built-in, or 'module.path:prefix' resolved by the caller."""
    if name not in BUILTIN:
        raise KeyError(name)
    return from_module(name, importlib.import_module(f"{__name__}.{name}"))
