"""Keeping a store sound (verify.py checks it): crash-safe merges and
rewrites of parts (compact, a tuner's trials, --force), and the tidying of merges a kill left half done."""

import json

import pyarrow as pa
import pyarrow.parquet as pq

from .files import (
    PART_KINDS,
    REPLACES,
    atomic_write,
    check_types,
    read_part,
)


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
        tables = [read_part(p) for p in parts]
        for p, t in zip(parts, tables):
            check_types(p, t, table)
        merged = pa.concat_tables(tables, promote_options="default")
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
