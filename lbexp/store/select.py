"""Selecting runs from a table of runs: by study, by conditions on any column, sorted, limited.

A condition is KEY OP VALUE with OP one of = != < <= > >=; `KEY=a,b` matches any of the values,
`KEY=null` a missing one (a run without dropout has `dropout.period=null`). Values are read as
Hydra reads override values (`true` is a bool, `0.1` a number); a value of the wrong type for
its column is an error, never an empty result.
"""

import re

import numpy as np
import yaml
from pandas.api import types as pdt

from ..errors import UserError
from ..record.columns import canonical

COND = re.compile(r"^\s*([A-Za-z_][\w.\-]*)\s*(<=|>=|!=|<|>|=)\s*(.*?)\s*$")
FORMS = "KEY=VALUE, KEY!=VALUE, KEY<VALUE, <=, >, >=, KEY=a,b (one of), KEY=null"


def select(df, study=None, where=(), sort=(), limit=None):
    if study is not None:
        if study not in set(df["study"].dropna()):
            have = sorted(set(df["study"].dropna()))
            raise UserError(f"no runs in study {study!r} (studies in the store: {', '.join(have) or 'none'})", "--study")
        df = df[df["study"] == study]
    for cond in where:
        df = df[_condition(df, cond)]
    if sort:
        keys = [canonical(k.lstrip("-")) for k in sort]
        for k in keys:
            _column(df, k, "--sort")
        df = df.sort_values(keys, ascending=[not k.startswith("-") for k in sort], kind="stable", na_position="last")
    if limit is not None:
        if limit < 0:
            raise UserError(f"must be >= 0, got {limit}", "--limit")
        df = df.head(limit)
    return df


LS_COLUMNS = ("run_id", "study", "variant", "seed", "status")     # then the paper's metrics (shown_in("paper"))


def shown(df, columns=None):
    """`lbexp ls`'s table: the comma-separated `columns` (canonical names; old ones accepted), or the
    run's labels, status and the paper's metrics; UserError naming --columns for one df lacks."""
    from ..record.columns import shown_in
    cols = [canonical(c) for c in columns.split(",")] if columns else [*LS_COLUMNS, *shown_in("paper")]
    bad = [c for c in cols if c not in df.columns]
    if bad:
        raise UserError(f"unknown column {bad[0]!r} (allowed: {', '.join(df.columns)})", "--columns")
    return df[cols]


def _column(df, key, opt):
    if key not in df.columns:
        raise UserError(f"unknown column {key!r} (allowed: {', '.join(df.columns)})", opt)
    return df[key]


def _condition(df, cond):
    m = COND.match(cond)
    if not m:
        raise UserError(f"{cond!r} is not a condition (forms: {FORMS})", "--where")
    key, op, val = canonical(m.group(1)), m.group(2), m.group(3)
    col = _column(df, key, "--where")
    if op in ("=", "!="):
        values = [val] if val.startswith("[") else val.split(",")   # a list value stays whole
        match = np.zeros(len(col), bool)
        for v in values:
            match |= _equal(col, key, v, cond)
        return ~match if op == "!=" else match
    number = _value(val)
    if not (pdt.is_numeric_dtype(col) and not pdt.is_bool_dtype(col)):
        raise UserError(f"{cond!r}: {key} is not a number column, so {op} does not apply", "--where")
    if isinstance(number, bool) or not isinstance(number, (int, float)):
        raise UserError(f"{cond!r}: {val!r} is not a number", "--where")
    return {"<": col < number, "<=": col <= number, ">": col > number, ">=": col >= number}[op].to_numpy()


def _value(val):
    try:
        return yaml.safe_load(val)       # bool("false") is True: parse as Hydra parses override values
    except yaml.YAMLError:
        return val


def _equal(col, key, val, cond):
    target = _value(val)
    if target is None:                   # KEY=null
        return col.isna().to_numpy()
    if pdt.is_bool_dtype(col) or pdt.is_numeric_dtype(col):
        kind = "bool" if pdt.is_bool_dtype(col) else "number"
        # a value of the wrong type matches nothing, which would read as "no such runs"
        if (kind == "bool") != isinstance(target, bool) or not isinstance(target, (bool, int, float)):
            raise UserError(f"{cond!r}: {key} holds a {kind}; {val!r} is not one"
                            + (" (allowed: true, false)" if kind == "bool" else ""), "--where")
        return (col == target).to_numpy()
    # text, or values of mixed types (a column the failures' rows fill too)
    match = (col.astype(str) == val).to_numpy().copy()     # to_numpy() can be a read-only view
    if isinstance(target, (bool, int, float)):
        match |= col.apply(lambda v, t=target: _same(v, t)).to_numpy(bool)
    return match


def _same(v, t):
    """v == t, and of the same kind (a bool is not the number 1), numpy's scalars included."""
    if isinstance(t, bool):
        return isinstance(v, (bool, np.bool_)) and bool(v) == t
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)) and v == t
