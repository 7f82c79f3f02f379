"""`lbexp migrate`: convert a store of layout 1 to the current layout, keeping every result.

Layout 1 hashed the labels (study, variant) into run ids and named input files by path. Here
every summary row is given the run_id the current release computes for its physics config
(identity.run_id, with the row's own NUMERICS_VERSION), its labels become memberships, and its
files are linked under the new id. Rows that differed only by their labels (one configuration
run in two studies) become one run that belongs to both; their metrics must agree bit for bit,
else the migration stops and changes nothing.

A run that named a file (network.init_file, a user plant) was hashed by the file's path, so
the content it read is unknown: its digest is recorded as 'unknown', an id no new run can have,
and a sweep of that configuration computes it afresh under its true id.

The new store is built beside the old one and swapped in by two renames; the old one is kept
as DIR.layout1 until the user deletes it.
"""

import json
import math
import os
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from .. import NUMERICS_VERSION
from ..config import schema
from ..config.resolved import resolve
from ..errors import UserError
from ..record.columns import METRICS, canonical, flatten, summary_schema, summary_table
from ..record.identity import DIGESTS, physics, run_id
from .files import LAYOUT, MARKER, config_text, layout, read_part
from .store import Store
from .views import other_versions

UNKNOWN = "unknown"
RENAMED = {"eval": "offtraj"}                     # config groups renamed since layout 1


def _old_digests(cfg):
    out = dict.fromkeys(DIGESTS)
    if cfg.network.init_file is not None:
        out["init_file"] = UNKNOWN
    if cfg.plant.name == "custom":
        out["plant"] = UNKNOWN
    return out


def _upgrade(cfg):
    """The resolved config of a stored one: keys added since layout 1 get their defaults from the schema."""
    return resolve(schema.fill({RENAMED.get(k, k): (dict(v) if isinstance(v, dict) else v) for k, v in cfg.items()}))


def _link(src, dst):
    try:
        os.link(src, dst)
    except OSError:            # another file system, or no hard links: copy
        shutil.copy2(src, dst)


def migrate(root):
    """Convert the store at `root`; returns lines for the user. Raises UserError (nothing changed)."""
    root = Path(root)
    here, full = Path.cwd().resolve(), root.resolve()
    if full == here or full in here.parents:
        # the conversion renames the store's directory: the shell's own directory would become the backup
        raise UserError(f"{root} is this shell's directory or holds it: migrate renames the store, so run it from "
                        f"outside, as `cd {full.parent} && lbexp migrate --store {full.name}`", "--store")
    backup = root.with_name(root.name + ".layout1")
    leftovers = _leftovers(root)
    if not root.exists() and backup.exists() and leftovers:
        # killed between its two renames: the converted store was complete before the first
        os.rename(leftovers[-1], root)
        return [f"finished an interrupted migration: {root} has layout {LAYOUT}; the original is kept as {backup}"]
    for d in leftovers:           # a migration killed while converting: its half-built store
        shutil.rmtree(d, ignore_errors=True)
    old = Store(root, any_layout=True)
    if not old.exists():
        raise UserError(f"no lbexp store at {root}", "--store")
    have = layout(root)
    if have == LAYOUT:
        note = other_versions(old)
        return [f"{root} already has layout {LAYOUT}: nothing to do"] + ([note] if note else [])
    if have != 1:
        raise UserError(f"{root} has layout {have}, which this release cannot convert", "--store")
    if backup.exists():
        raise UserError(f"{backup} exists (an earlier migration's copy): move it away first", "--store")
    with old.lock():
        live = [p.name for p in (root / "claims").glob("*") if not p.name.startswith(".")
                and old.claims.in_flight(p.name)] if (root / "claims").is_dir() else []
        if live:
            raise UserError(f"a sweep is running on {root} ({len(live)} runs in flight): let it finish", "--store")
        parts = old.parts()
        table = pa.concat_tables([read_part(p) for p in parts], promote_options="default") if parts else None
        rows = table.to_pylist() if table is not None else []
        tmp = root.with_name(f".{root.name}.migrating-{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        new = Store(tmp).open_for_writing()
        try:
            lines = _convert(old, new, rows)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    os.rename(root, backup)
    os.rename(tmp, root)
    note = other_versions(Store(root))
    return lines + [f"converted {root} to layout {LAYOUT}; the original is kept as {backup} (delete it when "
                    "satisfied)"] + ([note] if note else [])


def _leftovers(root):
    """The '.NAME.migrating-PID' directories of migrations whose process is gone."""
    import psutil
    out = []
    for d in sorted(root.parent.glob(f".{root.name}.migrating-*")):
        pid = d.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not psutil.pid_exists(int(pid)):
            out.append(d)
    return out


def _convert(old, new, rows):
    out_rows, labels, seen = [], set(), {}
    merged = unknown = 0
    metric_names = list(METRICS)
    for row in rows:
        rid0 = row["run_id"]
        cfg = _upgrade(old.config(rid0, complete=False))
        digests = _old_digests(cfg)
        unknown += any(v == UNKNOWN for v in digests.values())
        raw = row.get("numerics") or 1
        try:
            numerics = int(raw)
        except (TypeError, ValueError):  # a crafted or damaged row: nothing is converted (the tmp store is removed)
            raise UserError(f"run {str(rid0)[:40]}: numerics {str(raw)[:40]!r} is not a NUMERICS_VERSION; "
                            "`lbexp verify` lists the rows that hold one", "--store") from None
        rid = run_id(cfg, digests, numerics=numerics)
        labels.add((rid, row.get("study") or cfg.study, row.get("variant") or cfg.variant))
        if rid in seen:
            first = seen[rid]
            same = all(_same(first[m], row.get(k)) for k, m in ((k, canonical(k)) for k in row)
                       if m in metric_names and m != "wall_s")
            if not same:
                raise UserError(f"runs {first['_old']} and {rid0} have one configuration but different metrics; "
                                "nothing was changed", "--store")
            merged += 1
            continue
        old_row = {canonical(k): v for k, v in row.items()}
        new_row = {k: old_row.get(k) for k in summary_schema().names}
        new_row.update(flatten(cfg))
        new_row["run_id"] = rid
        for k, v in digests.items():
            new_row[f"digest.{k}"] = v
        new_row["numerics"] = str(numerics)
        new_row["_old"] = rid0
        seen[rid] = new_row
        _link(old.root / "trajectories" / f"{rid0}.parquet", new.root / "trajectories" / f"{rid}.parquet")
        (new.root / "configs" / f"{rid}.yaml").write_text(
            yaml.safe_dump(config_text(cfg, digests), sort_keys=True))
        out_rows.append(new_row)
    nfail = 0
    for rid0, body in old.failures().items():
        cfg = body.get("cfg")
        if not isinstance(cfg, dict):
            continue
        cfg = _upgrade(cfg)
        digests = _old_digests(cfg)
        rid = run_id(cfg, digests, numerics=NUMERICS_VERSION)
        labels.add((rid, cfg.study, cfg.variant))
        body = {**body, "run_id": rid, "cfg": physics(cfg),
                "digests": digests}
        (new.root / "failures" / f"{rid}.json").write_text(json.dumps(body, indent=1))
        nfail += 1
    for r in out_rows:
        r.pop("_old")
    if out_rows:
        pq.write_table(summary_table(out_rows), new.new_part_path(), compression="zstd")
    new.add_labels(sorted(labels))
    os.sync()
    (new.root / MARKER).write_text(f"lbexp store layout {LAYOUT}\n")
    lines = [f"{len(rows)} summary rows -> {len(out_rows)} runs ({merged} merged: one configuration stored "
             f"under several studies), {len(labels)} memberships, {nfail} failed runs"]
    if unknown:
        lines.append(f"{unknown} runs named an input file by path only: their digests are recorded as "
                     f"'{UNKNOWN}', so a sweep computes them afresh")
    return lines


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
