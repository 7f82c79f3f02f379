"""The store's summary table: one row per finished run, one column per config key, file digest,
metric and provenance field, with a fixed schema so that every Parquet part has the same one.

Columns: run_id, status, every physics config value by its dotted key (lists as JSON text; not
`runner.*`, not the labels study and variant, which live in the store's membership table),
digest.<file> (the input files a config names), sha256.<file> (the run's own stored files, as
written: `lbexp verify` checks them), the metrics, and provenance.py's columns.
"""

import dataclasses
import json
import math
import typing
from dataclasses import dataclass
from functools import lru_cache

import pyarrow as pa

from ..config import schema
from ..config.resolved import plain, require
from ..status import STORED
from . import provenance
from .identity import DIGESTS, LABELS, NOT_HASHED, NOT_HASHED_KEYS


@dataclass(frozen=True)
class Metric:
    """A summary metric: its column type, its definition in one line (docs/metrics.md has each at
    length), where it is shown besides show and query, and the quantity it measures, in words (a
    report's verdicts name it so). Where: `run` (lbexp run's lines), `compare` (lbexp compare's
    default), `paper` (the paper's Table I columns: report paper's table, the ladder's, the
    factorial's and fair's claims, and ls's default columns), `extra` (report paper's further
    columns), `paired` (report paper's paired table), `resnet` (report resnet's, whose selection
    criterion is e_rms^2 + 0.01 u_rms^2), `converge` (lbexp converge's table)."""
    type: pa.DataType
    definition: str
    shown: tuple = ()
    later: bool = False      # added after the first stores of layout 2: a part written before lacks it
    quantity: str = None


F, INT = pa.float64(), pa.int64()
_PHASES = {"transient": "t < metrics.transient_end", "steady": "t >= metrics.transient_end"}
# the one registry of metric names: the summary schema, every report's and command's metric lists
# (Metric.shown; tests/test_defaults.py fails on a name it lacks) and docs/metrics.md read it
REGISTRY = {
    "e_rms": Metric(F, "sqrt(sum_i (1/N) sum_t e_i(t)^2), e = x - x_d",
                    ("run", "compare", "paper", "paired", "resnet", "converge"), quantity="tracking error"),
    "ferr_rms": Metric(F, "the same for f - Phi_hat", ("run", "compare", "paper", "paired", "resnet", "converge"),
                       quantity="function approximation error"),
    "u_rms": Metric(F, "the same for u", ("run", "extra", "resnet", "converge"), quantity="control effort per step"),
    "u_paper": Metric(F, "u_rms on the paper's 0.01 s grid: u_rms sqrt(N_paper / n)",
                      ("run", "compare", "paper", "paired", "converge"), quantity="control effort"),
    **{f"{m}_{ph}": Metric(F, f"{m} over the steps with {when}", ("run",) if m == "e_rms" else (), later=True)
       for ph, when in _PHASES.items() for m in ("e_rms", "ferr_rms", "u_rms", "u_paper")},
    "u_max": Metric(F, "max over steps and components of abs(u_i)", ("run",)),
    "e_final": Metric(F, "norm(x(T) - x_d(T)) at the run's last state", ("run",)),
    "proj_active_share": Metric(F, "share of steps at whose start the continuous projection acted", ("run",)),
    "proj_rescaled_share": Metric(F, "share of steps after which theta_hat was scaled back onto the ball", later=True),
    "proj_overshoot": Metric(F, "the largest norm(theta_hat) / theta_bar - 1 that rescaling removed"),
    "diverged_at": Metric(F, "time of the step after which a state left solver.max_state (NaN if none)"),
    "offtraj_rms": Metric(F, "RMS of norm(f - Phi_hat(theta_hat(T))) at offtraj.points points off the trajectory",
                          ("run", "compare", "extra", "paired"), quantity="off-trajectory approximation error"),
    "offtraj_max": Metric(F, "the largest of those"),
    "theta_bar": Metric(F, "the projection radius"),
    "theta0_norm": Metric(F, "norm(theta_hat(0))"),
    "theta_moved": Metric(F, "norm(theta_hat(T) - theta_hat(0)) / norm(theta_hat(0))", ("run",), later=True),
    "learn_layers": Metric(INT, "weight layers whose relative change exceeds 1e-6", ("run",), later=True),
    "sat_share": Metric(F, "mean share of hidden neurons in force with a flat slope", ("run",), later=True),
    "rhs_evals": Metric(INT, "right-hand-side evaluations", ("run",)),
    "wall_s": Metric(F, "seconds of the simulation loop alone (a batch's, divided by its seeds)", ("run",)),
    "batch": Metric(INT, "seeds the run's batch carried (1: run alone)", later=True),
    # the composite family (law.kind other than gradient; NaN for the gradient law's runs)
    "testset_ferr": Metric(F, "mean over testset.points box points of norm(f - Phi_hat(theta_hat(T)))", (),
                           later=True, quantity="test-set approximation error"),
    "gamma_norm_max": Metric(F, "the largest norm(Gamma(t)) (spectral) over the run (law.kind=composite)", later=True),
    "gamma_min": Metric(F, "the smallest lambda_min(Gamma) on its sample grid; -inf where Gamma lost definiteness",
                        later=True),
    "gamma_final_min": Metric(F, "lambda_min(Gamma(T))", later=True),
    "gamma_iters_max": Metric(F, "the most power iterations one step's norm(Gamma) took (law.gamma_norm=power)", later=True),
}
METRICS = {name: m.type for name, m in REGISTRY.items()}     # name -> column type, in the schema's order


def shown_in(where):
    """The metrics (registry order) shown in `where` (Metric's docstring lists the places)."""
    return tuple(name for name, m in REGISTRY.items() if where in m.shown)


# metric columns that are not results: a measurement, and how the run was executed
MEASUREMENTS = ("wall_s", "batch")
PROVENANCE = provenance.COLUMNS
DIGEST_COLUMNS = tuple(f"digest.{d}" for d in DIGESTS)
# the run's own files in the store, by the sha256 of their bytes as written (null: no such file, or
# a run stored before lbexp recorded them)
STORED_FILES = ("trajectory", "layers", "config")
STORED_COLUMNS = tuple(f"sha256.{f}" for f in STORED_FILES)
STATUSES = STORED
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
    fields += [(k, pa.string()) for k in DIGEST_COLUMNS + STORED_COLUMNS]
    fields += list(METRICS.items())
    types = {"bool": pa.bool_(), "int": pa.int64()}
    fields += [(k, types.get(provenance.TYPES.get(k), pa.string())) for k in PROVENANCE]
    return pa.schema(fields)


@lru_cache(maxsize=1)
def required_columns():
    """The columns every summary part holds, whichever lbexp of layout 2 wrote it: run_id, status,
    the numerics, every config key and digest hashed since the first runs (not identity.NEUTRAL's,
    added later), and every metric not marked `later`. verify reports a part lacking one."""
    from .identity import NEUTRAL, NEUTRAL_DIGESTS
    neutral = {".".join(k) for k in NEUTRAL} | {".".join(k) for k in NOT_HASHED_KEYS}
    return ("run_id", "status", "numerics",
            *(k for k, _ in config_columns() if k not in neutral),
            *(f"digest.{d}" for d in DIGESTS if d not in NEUTRAL_DIGESTS),
            *(name for name, m in REGISTRY.items() if not m.later))


def flatten(cfg):
    """Dotted key -> value for every physics leaf of a resolved config (lists as JSON text)."""
    require(cfg, "flatten")
    return flatten_stored(plain(cfg))


def flatten_stored(cfg, prefix=""):
    """flatten of a config as the store holds it (a plain dict, perhaps of an older layout)."""
    out = {}
    for k, v in cfg.items():
        if prefix == "" and k in NOT_COLUMNS:
            continue
        if isinstance(v, dict):
            out.update(flatten_stored(v, f"{prefix}{k}."))
        elif isinstance(v, list):
            out[prefix + k] = json.dumps(v)
        else:
            out[prefix + k] = v
    return out


def summary_row(rec, command="", stored=None):
    """A Record (job.execute's) as a summary row; `stored`: file -> sha256 of the run's files as
    RunFiles encoded them."""
    row = {"run_id": rec.run_id, "status": rec.status}
    row.update(flatten(rec.cfg))
    row.update({f"digest.{k}": v for k, v in rec.digests.items()})
    row.update({f"sha256.{k}": v for k, v in (stored or {}).items()})
    for k in METRICS:
        row[k] = rec.metrics.get(k, math.nan)
    row.update(rec.provenance)
    row["command"] = command
    return row


def summary_table(rows):
    """rows as a pyarrow Table of the summary schema; a value the schema cannot hold (a seed
    beyond int64, say) is a ValueError naming the column, raised before anything is written."""
    try:
        return pa.Table.from_pylist(rows, schema=summary_schema())
    except (pa.ArrowException, OverflowError, TypeError) as exc:
        raise ValueError(f"a summary row does not fit the store's schema: {str(exc).splitlines()[0]}") from None
