"""A run's record: what a worker returns and the store keeps. Plain data, picklable.

Summary columns: run_id, seed, status, study, variant, the metrics, every config value as a
column named by its dotted key (lists as JSON text), and provenance. The column set and types
are fixed by the config schema, so every Parquet part file has one schema.
"""

import dataclasses
import datetime
import json
import math
import platform
import socket
import subprocess
import traceback
import typing
from functools import lru_cache
from pathlib import Path

import pyarrow as pa

from . import NUMERICS_VERSION, __version__
from .config import schema

METRICS = {
    "e_rms": pa.float64(), "ferr_rms": pa.float64(), "u_rms": pa.float64(), "u_paper": pa.float64(),
    **{f"{m}_{ph}": pa.float64() for ph in ("transient", "steady") for m in ("e_rms", "ferr_rms", "u_rms", "u_paper")},
    "u_max": pa.float64(), "e_final": pa.float64(), "proj_active": pa.float64(), "diverged_at": pa.float64(),
    "offtraj_rms": pa.float64(), "offtraj_max": pa.float64(), "theta_bar": pa.float64(),
    "theta0_norm": pa.float64(), "rhs_evals": pa.int64(), "wall_s": pa.float64(),
}
PROVENANCE = ("numerics", "lbexp_version", "git_commit", "python", "numpy", "numba", "scipy", "started_at", "host")
STATUSES = ("ok", "diverged", "failed")
NOT_COLUMNS = ("runner",)      # execution settings, not results


def _arrow_type(tp):
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _arrow_type(args[0])
    if origin in (list, dict, typing.List, typing.Dict):
        return pa.string()
    return {int: pa.int64(), float: pa.float64(), bool: pa.bool_(), str: pa.string()}[tp]


def config_columns(cls=schema.Config, prefix=""):
    """(dotted key, arrow type) for every leaf of the config schema."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = prefix + f.name
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            if f.name not in NOT_COLUMNS:
                out += config_columns(tp, key + ".")
        else:
            out.append((key, _arrow_type(tp)))
    return out


@lru_cache(maxsize=1)
def summary_schema():
    fields = [("run_id", pa.string()), ("status", pa.string())]
    fields += [(k, t) for k, t in config_columns()]
    fields += list(METRICS.items())
    fields += [(k, pa.string()) for k in PROVENANCE]
    return pa.schema(fields)


def flatten(cfg, prefix=""):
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


@lru_cache(maxsize=1)
def static_provenance():
    import numba
    import numpy
    import scipy
    return {"numerics": str(NUMERICS_VERSION), "lbexp_version": __version__, "git_commit": _git_commit(), "python": platform.python_version(),
            "numpy": numpy.__version__, "numba": numba.__version__, "scipy": scipy.__version__}


def _git_commit():
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def execute(job):
    """Worker entry point: (run_id, cfg) -> record dict. Never raises: a failure is a record."""
    from .simulate import simulate
    rid, cfg = job
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    rec = {"run_id": rid, "cfg": cfg, "started_at": started, "host": socket.gethostname()}
    try:
        res = simulate(cfg)
        rec.update(status=res.metrics["status"], metrics=res.metrics, traj=res.traj, columns=res.columns)
    except Exception as exc:  # recorded, never lost: the sweep goes on
        rec.update(status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
    return rec


def summary_row(rec, provenance):
    row = {"run_id": rec["run_id"], "status": rec["status"]}
    row.update(flatten(rec["cfg"]))
    for k in METRICS:
        row[k] = rec["metrics"].get(k, math.nan)
    row.update(provenance)
    row["started_at"], row["host"] = rec["started_at"], rec["host"]
    return row
