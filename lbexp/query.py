"""Selecting runs from a summary table by study and KEY=VALUE filters."""

import numpy as np
import yaml
from pandas.api import types as pdt

from .columns import canonical
from .errors import UserError


def select(df, study=None, where=()):
    if study is not None:
        if study not in set(df["study"].dropna()):
            have = sorted(set(df["study"].dropna()))
            raise UserError(f"no runs in study {study!r} (studies in the store: {', '.join(have) or 'none'})", "--study")
        df = df[df["study"] == study]
    for cond in where:
        if "=" not in cond:
            raise UserError(f"must be KEY=VALUE, got {cond!r}", "--where")
        key, val = cond.split("=", 1)
        key = canonical(key)
        if key not in df.columns:
            raise UserError(f"unknown column {key!r} (allowed: {', '.join(df.columns)})", "--where")
        col = df[key]
        try:
            target = yaml.safe_load(val)       # bool("false") is True: parse as Hydra parses override values
        except yaml.YAMLError:
            target = val
        if pdt.is_bool_dtype(col) or pdt.is_numeric_dtype(col):
            kind = "bool" if pdt.is_bool_dtype(col) else "number"
            # a value of the wrong type matches nothing, which would read as "no such runs"
            if (kind == "bool") != isinstance(target, bool) or not isinstance(target, (bool, int, float)):
                raise UserError(f"{key} holds a {kind}; {val!r} is not one"
                                + (" (allowed: true, false)" if kind == "bool" else ""), "--where")
            df = df[col == target]
        else:   # text, or values of mixed types (a column the failures' rows fill too)
            match = col.astype(str) == val
            if isinstance(target, (bool, int, float)):
                match |= col.apply(lambda v, t=target: _same(v, t))
            df = df[match]
    return df


def _same(v, t):
    """v == t, and of the same kind (a bool is not the number 1), numpy's scalars included."""
    if isinstance(t, bool):
        return isinstance(v, (bool, np.bool_)) and bool(v) == t
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)) and v == t
