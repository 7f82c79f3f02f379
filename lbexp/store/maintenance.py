"""Keeping a store sound: verify (every kind of file against its schema), crash-safe merges and
rewrites of parts (compact, a tuner's trials, --force), and the tidying of merges a kill left half done."""

import json

import pyarrow as pa
import pyarrow.parquet as pq

from ..record.columns import STATUSES, canonical, summary_schema
from .files import (
    LABEL_SCHEMA,
    PART_KINDS,
    REPLACES,
    SUBDIRS,
    TAG_SCHEMA,
    TMP,
    atomic_write,
    castable,
    load_yaml,
    missing_keys,
    read_part,
    store_files,
    tmp_owner,
)


def verify(store):
    """List of problems (empty when the store is sound)."""
    problems = []
    if not store.exists():
        return [f"{store.root}: not an lbexp store"]
    ids, torn = [], False
    want = summary_schema()
    for part in store.parts():
        try:
            t = pq.read_table(part)
            ids += t.column("run_id").to_pylist()
            bad = set(t.column("status").to_pylist()) - set(STATUSES)
            if bad:
                problems.append(f"{part}: unknown status {sorted(bad)}")
            for f in t.schema:
                name = canonical(f.name)
                if name in want.names and not castable(f.type, want.field(name).type):
                    problems.append(f"{part}: column {name} is {f.type}, not {want.field(name).type}")
        except Exception as exc:
            torn = True
            problems.append(f"{part}: unreadable ({type(exc).__name__}: {str(exc).splitlines()[0]})")
    for table in PART_KINDS:      # a store's contents are not trusted (Store.replaces)
        for part in store.all_parts(table):
            why = store.untrusted(part)
            if why:
                problems.append(f"{part}: {why}: refused, it replaces no part")
    for d in SUBDIRS:
        for p in (store.root / d).glob(f"{TMP}*"):
            if tmp_owner(p.name) is None:
                problems.append(f"{p}: not a temporary lbexp writes: left alone")
    for table, schema in (("labels", LABEL_SCHEMA), ("tags", TAG_SCHEMA)):
        for part in store.parts(table):
            try:
                t = pq.read_table(part)
                if t.schema.names != schema.names:
                    problems.append(f"{part}: columns {t.schema.names}, not {schema.names}")
                else:
                    t.cast(schema)
            except Exception as exc:
                problems.append(f"{part}: unreadable {table} part ({type(exc).__name__}: "
                                f"{str(exc).splitlines()[0] if str(exc) else ''})")
    seen, dups = set(), set()
    for r in ids:
        (dups if r in seen else seen).add(r)
    for r in sorted(dups):
        problems.append(f"run {r}: more than one summary row")
    for r in sorted(seen):
        tp = store.root / "trajectories" / f"{r}.parquet"
        cp = store.root / "configs" / f"{r}.yaml"
        if not tp.exists():
            problems.append(f"run {r}: trajectory missing ({tp})")
        if not cp.exists():
            problems.append(f"run {r}: config missing ({cp})")
    for tp in store_files(store.root / "trajectories", "*.parquet") + store_files(store.root / "layers", "*.parquet"):
        try:
            pq.read_metadata(tp)
        except Exception as exc:
            problems.append(f"{tp}: unreadable ({type(exc).__name__})")
    for cp in store_files(store.root / "configs", "*.yaml"):
        try:
            cfg = load_yaml(cp.read_text())
            missing = missing_keys(cfg) if isinstance(cfg, dict) else None
            if missing is None:
                problems.append(f"{cp}: not a config mapping")
            elif missing:
                problems.append(f"{cp}: config lacks {', '.join(missing)}")
        except Exception as exc:
            problems.append(f"{cp}: unreadable ({type(exc).__name__})")
    if torn:      # the unreadable part's runs are unknown: their intact files are not orphans
        problems.append("orphans not checked: a summary part is unreadable, so the runs it held are unknown")
        return problems
    # run files with no summary row: a sweep killed between writing them and its next commit
    # left them (harmless: a rerun of the run replaces them), unless a live sweep is about to commit
    for d, suffix in (("trajectories", ".parquet"), ("layers", ".parquet"), ("configs", ".yaml")):
        for fp in store_files(store.root / d, f"*{suffix}"):
            rid = fp.name[:-len(suffix)]
            if rid not in seen and not store.claims.in_flight(rid):
                problems.append(f"{fp}: orphan, no summary row names run {rid} (left by a killed sweep; "
                                f"rerunning its configuration replaces it, or delete the file)")
    for fp in store_files(store.root / "failures", "*.json"):
        try:
            json.loads(fp.read_text())
        except Exception:
            problems.append(f"{fp}: unreadable")
    return problems


def compact(store, only=None, table="summary"):
    """Merge the table's parts (all, or those of `only` still live) into one; the rows read back
    unchanged. Crash-safe: a kill at any instant leaves each run once (MERGED). Returns (before, after)."""
    with store.lock():
        finish_merges(store)
        parts = store.parts(table)
        n = len(parts)
        if only is not None:
            keep = {str(p) for p in only}
            parts = [p for p in parts if str(p) in keep]
        if len(parts) <= 1:
            return n, n
        merged = pa.concat_tables([read_part(p) for p in parts], promote_options="default")
        path = write_merged(store, merged, parts, "-compact", table)
        store.written[table] = [p for p in store.written[table] if str(p) not in {str(q) for q in parts}] + [path]
        return n, n - len(parts) + 1


def merge_written(store):
    """Merge the parts this Store object wrote, table by table (a tuner's trials: one part each)."""
    for table, parts in store.written.items():
        if len(parts) > 1:
            compact(store, only=list(parts), table=table)


def finish_merges(store):
    """Remove the parts a merged part replaces that a killed compact or delete left behind."""
    for table in PART_KINDS:
        for part in store.all_parts(table):
            for name in store.replaces(part):       # part names of this table only, never a path
                (part.parent / name).unlink(missing_ok=True)


def write_merged(store, table, replaced, suffix, name="summary"):
    """Write `table` as a new part that replaces the parts `replaced` (MERGED, REPLACES), then
    remove them: a kill between the two leaves a store that reads right and the next writer tidies."""
    meta = {**(table.schema.metadata or {}), REPLACES: json.dumps([p.name for p in replaced]).encode()}
    table = table.replace_schema_metadata(meta)
    path = store.new_part_path(suffix, table=name)
    atomic_write(path, lambda p: pq.write_table(table, p, compression="zstd"))
    for p in replaced:
        p.unlink(missing_ok=True)
    return path


def delete_rows(store, rids):
    """Remove the summary rows of `rids` (for --force), rewriting only the parts that hold them."""
    rids = set(rids)
    if not rids:
        return
    with store.lock():
        finish_merges(store)
        for part in store.parts():
            t = read_part(part)
            keep = [r not in rids for r in t.column("run_id").to_pylist()]
            if all(keep):
                continue
            kept = t.filter(pa.array(keep))
            if kept.num_rows:      # under a new name, so readers caching part names see the change
                write_merged(store, kept, [part], "-rewrite")
            else:
                part.unlink()
