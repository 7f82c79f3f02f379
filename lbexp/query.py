"""Selecting runs from a summary table by study and KEY=VALUE filters."""

import yaml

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
        if key not in df.columns:
            raise UserError(f"unknown column {key!r} (allowed: {', '.join(df.columns)})", "--where")
        col = df[key]
        if col.dtype == object:
            df = df[col.astype(str) == val]
        else:
            # bool("false") is True: parse as YAML, as Hydra parses override values
            try:
                target = yaml.safe_load(val)
            except yaml.YAMLError:
                raise UserError(f"cannot parse value {val!r} for column {key}", "--where") from None
            kind = "bool" if col.dtype == bool else "number"
            # a value of the wrong type matches nothing, which would read as "no such runs"
            if (kind == "bool") != isinstance(target, bool) or not isinstance(target, (bool, int, float)):
                raise UserError(f"{key} holds a {kind}; {val!r} is not one"
                                + (" (allowed: true, false)" if kind == "bool" else ""), "--where")
            df = df[col == target]
    return df
