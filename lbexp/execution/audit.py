"""`lbexp verify --rerun K`: audit a store you are handed by computing some of its runs again here.

K stored runs of this NUMERICS_VERSION, chosen at random (or all), are re-executed on this machine
into a scratch store that is deleted afterwards (the audited store is only read), and each new
summary row is compared with the stored one bit for bit: every column but provenance and
measurements (timing, the batch a run was computed in), the digests of the run's trajectory,
layer table and config included. A run id names one result on every machine (NUMERICS_VERSION 4),
so any difference is a defect: of that machine, of this one, or of the store.

Runs of another NUMERICS_VERSION keep their ids and are never served as this version's results
(the version enters every run id); they cannot be recomputed here, and the audit says so.
"""

import math
import random
import shutil
import tempfile
from dataclasses import dataclass

from .. import NUMERICS_VERSION
from ..config import schema
from ..config.resolved import resolve
from ..config.validate import validate
from ..errors import UserError
from ..record import provenance
from ..record.columns import MEASUREMENTS, PROVENANCE
from ..record.identity import NOT_HASHED_KEYS
from ..store.views import older_counts
from . import runner

# what a rerun's row may differ in: where and when it ran, how long it took, how it was batched
# (solver.batch: a batched run has the single-seed bits, so the key is not hashed, nor stored in the
# run's config file, and a rerun runs at this machine's width)
NOT_COMPARED = frozenset(PROVENANCE) | frozenset(MEASUREMENTS) | frozenset(".".join(k) for k in NOT_HASHED_KEYS)
# the provenance printed beside a difference, for both sides
SIDES = ("cpu", "blas_core", "numpy", "numba", "llvmlite")


@dataclass(frozen=True)
class Rerun:
    run_id: str
    column: str = None         # the first column that differs (None: the same bits)
    stored: object = None
    here: object = None
    stored_side: tuple = ()    # (name, value) of SIDES, as the stored row records them
    error: str = None          # why the run could not be computed again


@dataclass(frozen=True)
class Audit:
    runs: tuple                # Rerun, one per chosen run
    considered: int            # runs of this NUMERICS_VERSION in the store
    other_versions: dict       # NUMERICS_VERSION -> runs of it, not rerun
    sample_seed: int
    here_side: tuple

    @property
    def different(self):
        return [r for r in self.runs if r.column is not None or r.error is not None]


def parse_count(text):
    """--rerun's value: a positive integer, or `all` (None)."""
    if str(text).strip().lower() == "all":
        return None
    try:
        k = int(str(text).strip())
    except ValueError:
        raise UserError(f"{text!r} is not a number of runs (allowed: a positive integer, or all)", "--rerun") from None
    if k <= 0:
        raise UserError(f"{k} runs: nothing to rerun (allowed: a positive integer, or all)", "--rerun")
    return k


def _key(v):
    """A value as compared: floats by their bits (NaN equal to NaN, 0.0 unequal to -0.0), null as None."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    if isinstance(v, float):
        return v.hex()
    if hasattr(v, "item"):          # numpy scalars
        return _key(v.item())
    return v


def first_difference(stored, here):
    """(column, stored value, value here) of the first compared column that differs, or None."""
    for col in sorted(set(stored) | set(here)):
        if col in NOT_COMPARED or col == "run_id":
            continue
        if _key(stored.get(col)) != _key(here.get(col)):
            return col, stored.get(col), here.get(col)
    return None


def choose(rows, k, seed):
    """The run ids to rerun: k of this version's rows at random (all for None), in run-id order."""
    ids = sorted(rows)
    if k is None:
        return ids
    return sorted(random.Random(seed).sample(ids, k))


def audit(store, k, seed=None, options=None):
    """Rerun k (None: all) of the store's runs of this NUMERICS_VERSION here; an Audit."""
    if not store.exists():
        raise UserError(f"{store.root}: not an lbexp store", "--store")
    df = store.summary()
    current = df[df["numerics"].astype(str) == str(NUMERICS_VERSION)]
    other = older_counts(df["numerics"])
    if current.empty:
        old = ", ".join(f"{n} of version {v}" for v, n in sorted(other.items()))
        raise UserError(f"{store.root}: no runs of NUMERICS_VERSION {NUMERICS_VERSION} to rerun"
                        + (f" ({old}: this lbexp computes version {NUMERICS_VERSION} only, and never serves "
                           "them as its results)" if old else " (the store holds no finished run)"), "--rerun")
    if k is not None and k > len(current):
        raise UserError(f"{k} runs asked, the store holds {len(current)} of NUMERICS_VERSION {NUMERICS_VERSION} "
                        f"(allowed: 1 to {len(current)}, or all)", "--rerun")
    seed = random.SystemRandom().randrange(1 << 31) if seed is None else int(seed)
    rows = {r["run_id"]: r for r in current.to_dict("records")}
    chosen = choose(rows, k, seed)
    here = dict(provenance.static())
    scratch = tempfile.mkdtemp(prefix="lbexp-rerun-")
    try:
        results = _recompute(store, chosen, scratch, options)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    out = []
    for rid in chosen:
        side = tuple((s, rows[rid].get(s)) for s in SIDES)
        got = results.get(rid)
        if isinstance(got, str):
            out.append(Rerun(rid, stored_side=side, error=got))
            continue
        diff = first_difference(rows[rid], got)
        out.append(Rerun(rid, *(diff or (None, None, None)), stored_side=side))
    return Audit(tuple(out), len(current), other, seed, tuple((s, here.get(s)) for s in SIDES))


def _config(store, rid):
    """The stored config of `rid` as a resolved, validated Config (its labels at their defaults)."""
    body = {k: v for k, v in store.config(rid).items() if k != "digests"}
    cfg = resolve(schema.fill(body))
    validate(cfg)
    return cfg


def _recompute(store, chosen, scratch, options):
    """run id -> its new summary row, or the reason it could not be computed again."""
    from ..record.identity import run_id
    from ..store import Store
    out, cfgs, ids = {}, [], []
    for rid in chosen:
        try:
            cfg = _config(store, rid)
            have = run_id(cfg)
        except UserError as exc:
            out[rid] = f"cannot rerun: {exc}"
            continue
        if have != rid:
            out[rid] = (f"cannot rerun: its config gives run id {have} here (an input file it names differs, "
                        "or the config was edited)")
            continue
        cfgs.append(cfg)
        ids.append(rid)
    if cfgs:
        tmp = Store(scratch)
        opts = options or runner.Options(executor="serial", quiet=True)
        runner.sweep(cfgs, tmp, opts)
        new = {r["run_id"]: r for r in tmp.summary().to_dict("records")}
        fails = tmp.failures()
        for rid in ids:             # each config's run id is its stored one (checked above)
            if rid in new:
                out[rid] = new[rid]
            else:
                err = (fails.get(rid) or {}).get("error", "no result")
                out[rid] = f"failed here: {str(err).splitlines()[0] if err else 'no result'}"
    return out
