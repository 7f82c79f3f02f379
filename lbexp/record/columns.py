"""The store's summary table: one row per finished run, one column per config key, file digest,
metric and provenance field, with a fixed schema so that every Parquet part has the same one.

Columns: run_id, status, every physics config value by its dotted key (lists as JSON text; not
`runner.*`, not the labels study and variant, which live in the store's membership table),
digest.<file>, the metrics, and provenance.py's columns.
"""

import dataclasses
import json
import math
import typing
from functools import lru_cache

import pyarrow as pa

from ..config import schema
from . import provenance
from .identity import DIGESTS, LABELS, NOT_HASHED

METRICS = {
    "e_rms": pa.float64(), "ferr_rms": pa.float64(), "u_rms": pa.float64(), "u_paper": pa.float64(),
    **{f"{m}_{ph}": pa.float64() for ph in ("transient", "steady") for m in ("e_rms", "ferr_rms", "u_rms", "u_paper")},
    "u_max": pa.float64(), "e_final": pa.float64(), "proj_active_share": pa.float64(),
    "proj_rescaled_share": pa.float64(), "proj_overshoot": pa.float64(), "diverged_at": pa.float64(),
    "offtraj_rms": pa.float64(), "offtraj_max": pa.float64(), "theta_bar": pa.float64(),
    "theta0_norm": pa.float64(), "theta_moved": pa.float64(), "learn_layers": pa.int64(), "sat_share": pa.float64(),
    "rhs_evals": pa.int64(), "wall_s": pa.float64(), "batch": pa.int64(),
}
# metric columns that are not results: a measurement, and how the run was executed
MEASUREMENTS = ("wall_s", "batch")
PROVENANCE = provenance.COLUMNS
DIGEST_COLUMNS = tuple(f"digest.{d}" for d in DIGESTS)
STATUSES = ("ok", "diverged", "failed")
NOT_COLUMNS = NOT_HASHED + LABELS


# columns renamed in this release, accepted under their old names until the next (CHANGELOG.md)
ALIASES = {"proj_active": "proj_active_share", "proj_rescaled": "proj_rescaled_share",
           "eval.points": "offtraj.points", "eval.radius": "offtraj.radius"}


def canonical(name):
    """A column's current name, for one given under its old one."""
    return ALIASES.get(name, name)


def _arrow_type(tp):
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _arrow_type(args[0])
    if origin in (list, dict, typing.List, typing.Dict):
        return pa.string()
    return {int: pa.int64(), float: pa.float64(), bool: pa.bool_(), str: pa.string()}[tp]


def config_columns(cls=schema.Config, prefix=""):
    """(dotted key, arrow type) for every physics leaf of the config schema."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not prefix and f.name in NOT_COLUMNS:
            continue
        key = prefix + f.name
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out += config_columns(tp, key + ".")
        else:
            out.append((key, _arrow_type(tp)))
    return out


@lru_cache(maxsize=1)
def summary_schema():
    fields = [("run_id", pa.string()), ("status", pa.string())]
    fields += config_columns()
    fields += [(k, pa.string()) for k in DIGEST_COLUMNS]
    fields += list(METRICS.items())
    types = {"bool": pa.bool_(), "int": pa.int64()}
    fields += [(k, types.get(provenance.TYPES.get(k), pa.string())) for k in PROVENANCE]
    return pa.schema(fields)


def flatten(cfg, prefix=""):
    """Dotted key -> value for every physics leaf of a config (lists as JSON text)."""
    out = {}
    for k, v in cfg.items():
        if prefix == "" and k in NOT_COLUMNS:
            continue
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        elif isinstance(v, list):
            out[prefix + k] = json.dumps(v)
        else:
            out[prefix + k] = v
    return out


def summary_row(rec, command=""):
    """A record (job.execute's) as a summary row."""
    row = {"run_id": rec["run_id"], "status": rec["status"]}
    row.update(flatten(rec["cfg"]))
    row.update({f"digest.{k}": v for k, v in rec["digests"].items()})
    for k in METRICS:
        row[k] = rec["metrics"].get(k, math.nan)
    row.update(rec["provenance"])
    row["command"] = command
    return row


def summary_table(rows):
    """rows as a pyarrow Table of the summary schema; a value the schema cannot hold (a seed
    beyond int64, say) is a ValueError naming the column, raised before anything is written."""
    try:
        return pa.Table.from_pylist(rows, schema=summary_schema())
    except (pa.ArrowException, OverflowError, TypeError) as exc:
        raise ValueError(f"a summary row does not fit the store's schema: {str(exc).splitlines()[0]}") from None
