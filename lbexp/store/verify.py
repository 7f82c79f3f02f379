"""lbexp verify: every file of a store against what lbexp wrote.

A store may come from someone else, so nothing in it is trusted: each part against the summary
schema and the columns every part holds; each run's trajectory, layer table and config against the
sha256 its summary row recorded when they were written (runs stored before lbexp recorded it: read
whole); each config against its run id (an edited config no longer hashes to it); studies.db by
opening it; and every file lbexp does not write reported, never parsed as ours.
"""

import json
import sqlite3

import pyarrow.parquet as pq

from .. import NUMERICS_VERSION
from ..errors import first_line
from ..record.columns import STATUSES, STORED_COLUMNS, canonical, required_columns
from ..record.identity import file_sha256, stored_run_id
from .files import (
    LABEL_SCHEMA,
    MARKER,
    MAX_TEXT_BYTES,
    PART_KINDS,
    PART_NAME,
    RUN_ID,
    SUBDIRS,
    TAG_SCHEMA,
    TMP,
    links_out,
    load_yaml,
    missing_keys,
    read_text,
    store_files,
    tmp_owner,
    type_mismatches,
)

# a run's own files: (directory, suffix), by the name of their sha256.<file> column
RUN_FILES = {"trajectory": ("trajectories", ".parquet"), "layers": ("layers", ".parquet"),
             "config": ("configs", ".yaml")}
# the suffix of the files lbexp writes in a directory of runs: <run_id><suffix> (besides its
# temporaries and locks, dot-files all); a part table's files are PART_NAME's
SUFFIX = {"failures": ".json", "claims": "", **dict(RUN_FILES.values())}
TUNE_FILES = ("studies.db", "studies.db-journal", "studies.db-wal", "studies.db-shm")


def verify(store):
    """List of problems (empty when the store is sound)."""
    if not store.exists():
        return [f"{store.root}: not an lbexp store"]
    problems = []
    rows, torn = _summary(store, problems)
    _untrusted(store, problems)
    _unknown(store, problems)
    _side_tables(store, problems)
    _run_files(store, rows, problems)
    _tune(store, problems)
    if torn:      # the unreadable part's runs are unknown: their intact files are not orphans
        problems.append("orphans not checked: a summary part is unreadable, so the runs it held are unknown")
        return problems
    _orphans(store, rows, problems)
    return problems


def _summary(store, problems):
    """run_id -> its row's numerics and sha256.* values, over every live part; whether one is torn."""
    rows, torn = {}, False
    required = required_columns()
    for part in store.parts():
        try:
            t = pq.read_table(part)
        except Exception as exc:
            torn = True
            problems.append(f"{part}: unreadable ({first_line(exc)})")
            continue
        names = [canonical(n) for n in t.column_names]
        t = t.rename_columns(names)
        lacks = [c for c in required if c not in names]
        if lacks:
            problems.append(f"{part}: lacks column(s) {', '.join(lacks[:8])}{' ...' if len(lacks) > 8 else ''} "
                            "that every summary part holds")
        for name, have, should in type_mismatches(t, "summary"):
            problems.append(f"{part}: column {name} is {have}, not {should}")
        if "run_id" not in names:
            torn = True
            continue
        if "status" in names:
            bad = set(t.column("status").to_pylist()) - set(STATUSES)
            if bad:
                problems.append(f"{part}: unknown status {sorted(bad)}")
        kept = [c for c in ("numerics", *STORED_COLUMNS) if c in names]
        for r in t.select(["run_id", *kept]).to_pylist():
            rid = r.pop("run_id")
            if not isinstance(rid, str) or not RUN_ID.fullmatch(rid):
                problems.append(f"{part}: run_id {str(rid)[:40]!r} is not a run id lbexp writes: its files "
                                "are not looked for")
            elif rid in rows:
                problems.append(f"run {rid}: more than one summary row")
            else:
                rows[rid] = r
    return rows, torn


def _untrusted(store, problems):
    for table in PART_KINDS:      # a store's contents are not trusted (Store.replaces)
        for part in store.all_parts(table):
            why = store.untrusted(part)
            if why:
                problems.append(f"{part}: {why}: refused, it replaces no part")


def _unknown(store, problems):
    """Files lbexp does not write: reported, left alone, never read as ours."""
    top = set(SUBDIRS) | {MARKER, "tune"}
    found = links_out(store.root)
    links = {p.name for p, _ in found}
    for p, why in found:
        problems.append(f"{p}: {why}: lbexp writes only inside a store, and a writer refuses this one")
    for p in sorted(store.root.iterdir()):
        if p.name not in top and not p.name.startswith("."):
            problems.append(f"{p}: not a file lbexp writes: left alone")
        elif p.name.startswith(".lock") and p.is_symlink():
            problems.append(f"{p}: a symbolic link where lbexp keeps a lock: a writer refuses it")
    for d in SUBDIRS:
        if d in links:
            continue
        for p in sorted((store.root / d).iterdir()) if (store.root / d).is_dir() else ():
            if p.name.startswith(TMP):
                if tmp_owner(p.name) is None:
                    problems.append(f"{p}: not a temporary lbexp writes: left alone")
            elif not p.name.startswith(".") and not _ours(d, p):
                problems.append(f"{p}: not a file lbexp writes: left alone")
    tune = store.root / "tune"
    if tune.is_dir() and "tune" not in links:
        for p in sorted(tune.iterdir()):
            if not (p.name in TUNE_FILES or p.name.startswith(".")
                    or (p.name.startswith("fair-") and p.name.endswith(".json"))):
                problems.append(f"{p}: not a file lbexp writes: left alone")


def _ours(d, p):
    if not p.is_file():
        return False
    if d in PART_KINDS:
        return bool(PART_NAME.fullmatch(p.name))
    suffix = SUFFIX[d]
    return p.name.endswith(suffix) and bool(RUN_ID.fullmatch(p.name[:len(p.name) - len(suffix)]))


def _side_tables(store, problems):
    for table, schema in (("labels", LABEL_SCHEMA), ("tags", TAG_SCHEMA)):
        for part in store.parts(table):
            try:
                t = pq.read_table(part)
                if t.schema.names != schema.names:
                    problems.append(f"{part}: columns {t.schema.names}, not {schema.names}")
                for name, have, should in type_mismatches(t, table):      # as the readers check them
                    problems.append(f"{part}: column {name} is {have}, not {should}")
            except Exception as exc:
                problems.append(f"{part}: unreadable {table} part ({first_line(exc)})")


def _run_files(store, rows, problems):
    """Each run's files: present, with the bytes its row recorded (or whole, for a run stored before
    lbexp recorded them); its config complete, and hashing to its run id."""
    for rid, row in sorted(rows.items()):
        for name, (d, suffix) in RUN_FILES.items():
            path = store.run_files.path(d, rid, suffix)
            digest = row.get(f"sha256.{name}")
            if not path.is_file():
                if name != "layers" or digest:
                    problems.append(f"run {rid}: {name} missing ({path})")
                continue
            try:
                if name == "config" and path.stat().st_size > MAX_TEXT_BYTES:   # not hashed: read_text's bound
                    problems.append(f"{path}: holds {path.stat().st_size} bytes, more than the {MAX_TEXT_BYTES} a "
                                    "config lbexp writes holds: restore it, or rerun its run with --force")
                    continue
                if digest and file_sha256(path) != digest:
                    problems.append(f"{path}: its bytes are not those written (sha256 differs from the one "
                                    "its summary row recorded): restore it, or rerun its run with --force")
                elif not digest and suffix == ".parquet":
                    pq.read_table(path)          # no digest recorded: every page decoded
                if name == "config":             # even with its bytes intact: hashed to its run id
                    _config(path, rid, row.get("numerics"), problems)
            except Exception as exc:
                problems.append(f"{path}: unreadable ({first_line(exc)})")


def _config(path, rid, numerics, problems):
    cfg = load_yaml(read_text(path))
    missing = missing_keys(cfg) if isinstance(cfg, dict) else None
    if missing is None:
        problems.append(f"{path}: not a config mapping")
    elif missing:
        problems.append(f"{path}: config lacks {', '.join(missing)}")
    else:
        body = {k: v for k, v in cfg.items() if k != "digests"}
        have = stored_run_id(body, cfg["digests"] or {}, numerics=int(numerics or NUMERICS_VERSION))
        if have != rid:
            problems.append(f"{path}: does not hash to its run id (it gives {have}): edited since it was "
                            "written; restore it, or rerun its run with --force")


def _tune(store, problems):
    db = store.root / "tune" / "studies.db"
    if db.exists():
        try:
            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
            try:
                check = con.execute("PRAGMA quick_check").fetchone()[0]
                tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            finally:
                con.close()
            if check != "ok":
                problems.append(f"{db}: damaged SQLite database ({check})")
            elif not {"studies", "trials"} <= tables:
                problems.append(f"{db}: not an Optuna studies database (no studies and trials tables)")
        except sqlite3.Error as exc:
            problems.append(f"{db}: not a readable SQLite database ({first_line(exc)})")
    for plan in store_files(store.root / "tune", "fair-*.json") if (store.root / "tune").is_dir() else ():
        try:
            json.loads(read_text(plan))
        except (OSError, ValueError) as exc:
            problems.append(f"{plan}: unreadable fair-comparison plan ({first_line(exc)})")


def _orphans(store, rows, problems):
    """Run files with no summary row: a sweep killed between writing them and its next commit left
    them (harmless: a rerun of the run replaces them), unless a live sweep is about to commit.

    A live sweep may also have committed the run and released its claim after `rows` was read: a
    candidate is checked again against the summary as it is now, so it is not called an orphan."""
    candidates = []
    for name, (d, suffix) in RUN_FILES.items():
        for fp in store_files(store.root / d, f"*{suffix}"):
            rid = fp.name[:-len(suffix)]
            if rid in rows or not RUN_ID.fullmatch(rid) or store.claims.in_flight(rid):
                continue
            candidates.append((fp, rid, suffix))
    if candidates:
        now = type(store)(store.root).finished_ids()      # a fresh reader: the parts as they are now
        candidates = [c for c in candidates if c[1] not in now]
    for fp, rid, suffix in candidates:
        problems.append(f"{fp}: orphan, no summary row names run {rid} (left by a killed sweep; "
                        f"rerunning its configuration replaces it, or delete the file)")
        try:
            if suffix == ".parquet":
                pq.read_metadata(fp)
        except Exception as exc:
            problems.append(f"{fp}: unreadable ({first_line(exc)})")
    for fp in store_files(store.root / "failures", "*.json"):
        try:
            json.loads(read_text(fp))
        except Exception:
            problems.append(f"{fp}: unreadable")
