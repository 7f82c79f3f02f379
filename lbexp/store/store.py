"""The run store: Parquet tables, content-addressed by run_id, safe against kills and neighbours.

    the files: store/files.py's docstring draws the layout

Labels are outside the run_id (identity.py): a sweep records the membership of every run of its
grid, those it skips as already stored too, so a run is computed once and may belong to any
number of studies. Labels are written before the runs they name (a kill leaves at most a
membership of a run not yet stored, which no join shows), and read back deduplicated.

How files are written, and made durable: store/files.py and store/run_files.py.
"""

import contextlib
import datetime
import errno
import fcntl
import os
import time
import uuid
from pathlib import Path

import psutil
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import UserError
from ..record.columns import canonical, summary_schema, summary_table
from . import maintenance, views
from .claims import Claims
from .files import (
    LABEL_SCHEMA,
    LAYOUT,
    MARKER,
    PART_KINDS,
    PART_NAME,
    SUBDIRS,
    TAG_SCHEMA,
    TMP,
    atomic_write,
    check_types,
    layout,
    links_out,
    merged_from,
    read_part,
    tmp_owner,
    write_bytes,
)
from .run_files import RunFiles
from .tune_files import TuneFiles
from .verify import verify as verify_store

MERGE_RETRIES = 20      # listings read again when a part vanishes mid-read (Store.read_parts)


class Store:
    def __init__(self, root, any_layout=False):
        self.root = Path(root)
        self._seen_parts, self._finished = set(), {}
        self._replaced = {}           # merged part path -> the part names it replaces (parts are immutable)
        self._untrusted = {}          # merged part path -> why its metadata was refused
        self.written = {t: [] for t in PART_KINDS}   # parts this Store object wrote, by table (tune merges its trials')
        self.claims = Claims(self.root, self.lock)   # runs in flight (claims.py)
        self.run_files = RunFiles(self.root)         # each run's trajectory, layers, config, failure (run_files.py)
        self.tune = TuneFiles(self.root)             # lbexp tune's studies and plans (tune_files.py)
        if self.root.exists() and not self.root.is_dir():
            raise UserError(f"{root} exists and is not a directory", "--store")
        if self.root.is_dir() and any(self.root.iterdir()) and not (self.root / MARKER).exists():
            raise UserError(f"{root} is a non-empty directory that is not an lbexp store", "--store")
        if not any_layout and self.exists():
            try:
                have = layout(self.root)
            except (OSError, ValueError):
                raise UserError(f"{self.root / MARKER} is not a store marker lbexp can read", "--store") from None
            if have < LAYOUT:
                raise UserError(f"{root} is a store of an earlier lbexp (layout {have}, this release reads "
                                f"{LAYOUT}); convert it with `lbexp migrate --store {root}`", "--store")
            if have > LAYOUT:
                raise UserError(f"{root} was written by a newer lbexp (layout {have}, this release reads "
                                f"{LAYOUT}); upgrade lbexp", "--store")

    # -- writing --------------------------------------------------------------------------------
    def open_for_writing(self):
        self.refuse_links()
        try:
            for d in SUBDIRS:
                (self.root / d).mkdir(parents=True, exist_ok=True)
            if not (self.root / MARKER).exists():
                write_bytes(self.root / MARKER, f"lbexp store layout {LAYOUT}\n".encode())
        except OSError as exc:
            raise UserError(f"cannot create the store at {self.root}: {exc.strerror}", "--store") from None
        for d in SUBDIRS:       # temporaries of processes of this host that no longer run
            for p in (self.root / d).glob(f"{TMP}*"):
                pid = tmp_owner(p.name)          # a name lbexp did not write is left for verify to report
                if pid is not None and not psutil.pid_exists(pid):
                    p.unlink(missing_ok=True)
        self.claims.clean()
        maintenance.finish_merges(self)
        return self

    def refuse_links(self):
        """Refuse a store whose directories are symbolic links: lbexp writes only inside the store."""
        for p, why in links_out(self.root):
            raise UserError(f"{p} is {why}: lbexp writes only inside a store; make it a directory of the "
                            "store (lbexp verify lists what else is wrong)", "--store")

    @contextlib.contextmanager
    def writing(self):
        """An OSError inside (the store deleted or unmounted under a sweep, the disk full) becomes
        one line naming --store and the file, not a traceback."""
        try:
            yield
        except OSError as exc:
            what = exc.strerror or str(exc).splitlines()[0]
            where = f" ({exc.filename})" if exc.filename else ""
            raise UserError(f"cannot write to the store at {self.root}: {what}{where}", "--store") from None

    def write_summary(self, rows):
        """Append rows as one new part file (the commit point of those runs): dicts, or the one-row
        tables summary_table made of them (a sweep converts each row as it arrives, to check it)."""
        if not rows:
            return
        table = pa.concat_tables(rows) if isinstance(rows[0], pa.Table) else summary_table(rows)
        if self.run_files.unsynced:   # the rows' run files are durable before the rows are
            os.sync()
            self.run_files.unsynced = False
        self._add_part("summary", table, compression="zstd")
        for rid in table.column("run_id").to_pylist():
            (self.root / "failures" / f"{rid}.json").unlink(missing_ok=True)

    def new_part_path(self, suffix="", table="summary"):
        return self.root / table / f"part-{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:12]}{suffix}.parquet"

    def _add_part(self, name, table, **parquet):
        """Write `table` as a new part of the table `name` (atomically), and remember it (written)."""
        path = self.new_part_path(table=name)
        atomic_write(path, lambda p: pq.write_table(table, p, **parquet))
        self.written[name].append(path)

    def add_labels(self, rows):
        """Record memberships [(run_id, study, variant)] not recorded yet; returns how many were new."""
        have = set(map(tuple, self.labels().itertuples(index=False)))
        new = sorted(set(rows) - have)
        if new:
            self._add_part("labels", pa.Table.from_pylist([dict(zip(LABEL_SCHEMA.names, r)) for r in new],
                                                          schema=LABEL_SCHEMA))
        return len(new)

    def tag(self, prefixes, tags):
        """`lbexp tag`: every (key, value) of `tags` on each run a prefix of `prefixes` names (one
        line for a prefix that names no run, or several), in one locked write; the run ids."""
        rids = [self.run_id_of(p) for p in prefixes]
        if not rids or not tags:
            raise UserError("needs at least one run id and one KEY=VALUE", "tag")
        self.open_for_writing()
        with self.writing():
            self.add_tags([(r, k, v) for r in rids for k, v in tags])
        return rids

    def add_tags(self, rows):
        """Record tags [(run_id, key, value)]; a later value of the same key replaces an earlier one."""
        if not rows:
            return
        # microseconds: two tag commands within a second must still order (the latest value wins)
        at = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="microseconds")
        self._add_part("tags", pa.Table.from_pylist([{"run_id": r, "key": k, "value": v, "at": at} for r, k, v in rows],
                                                    schema=TAG_SCHEMA))

    def lock(self, name=".lock"):
        """An exclusive lock, held while the returned file is open: the store's, for rewrites
        (compact, delete), or another one by name (CLAIMS_LOCK)."""
        self.refuse_links()
        path = self.root / name
        try:          # never through a symbolic link: a dangling one would create its target outside
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            why = "is a symbolic link" if exc.errno == errno.ELOOP else f"cannot be opened: {exc.strerror}"
            raise UserError(f"{path} {why}: lbexp locks only files of its own inside a store", "--store") from None
        fh = os.fdopen(fd, "a+")
        fcntl.flock(fh, fcntl.LOCK_EX)
        return fh

    # -- reading --------------------------------------------------------------------------------
    def exists(self):
        return (self.root / MARKER).exists()

    def all_parts(self, table):
        """The table's part files: names lbexp writes only (files.PART_NAME); verify reports the rest."""
        return sorted(p for p in (self.root / table).glob("part-*.parquet") if PART_NAME.fullmatch(p.name))

    def replaces(self, part):
        """The part names a merged part replaces (files.merged_from); untrusted() says why none."""
        key = str(part)
        if key not in self._replaced:
            names, why = merged_from(part)
            if names is None:
                return ()
            if why:
                self._untrusted[key] = why
            self._replaced[key] = names
        return self._replaced[key]

    def untrusted(self, part):
        """Why a merged part's metadata was refused (Store.replaces), or None."""
        self.replaces(part)
        return self._untrusted.get(str(part))

    def parts(self, table="summary"):
        """The table's live parts: not those a merged part present replaces (a kill mid-compact)."""
        found = self.all_parts(table)
        gone = {name for p in found for name in self.replaces(p)}
        return [p for p in found if p.name not in gone]

    def read_parts(self, table="summary", columns=None):
        """[(part, pyarrow Table)] of the table's live parts, read as one consistent set: a part that
        vanishes while they are read (a compaction, or a tuner merging its trials, replaced it) means
        the listing is read again, so a reader racing a merge never fails and never sees a row twice."""
        for _ in range(MERGE_RETRIES):
            try:
                parts = [(p, read_part(p, columns=columns)) for p in (self.parts(table) if self.exists() else [])]
            except FileNotFoundError:
                self._replaced.clear()
                continue
            for p, t in parts:
                check_types(p, t, table)
            return parts
        raise UserError(f"the {table} parts of {self.root} kept changing while they were read (a compaction in a "
                        "loop?); try again", "--store")

    def summary(self, columns=None):
        import pandas as pd
        tables = [t for _, t in self.read_parts("summary", columns)]
        if not tables:
            return pd.DataFrame({f.name: pd.Series(dtype=f.type.to_pandas_dtype()) for f in summary_schema()})
        # parts written before a column was added lack it: those rows read as null there; a part
        # written before a column was renamed has it under its old name (columns.ALIASES)
        tables = [t.rename_columns([canonical(c) for c in t.column_names]) for t in tables]
        return pa.concat_tables(tables, promote_options="default").to_pandas()

    def finished_ids(self):
        """run_id -> status for every summary row (ok or diverged).

        Incremental: only summary parts not read before are read, so a sweep can ask again before
        each run at little cost (another sweep on the same store may have finished it meanwhile).
        compact and delete_rows write new parts under new names and remove the old ones.
        """
        if not self.exists():
            return {}
        parts = {str(p) for p in self.parts()}
        if not parts >= self._seen_parts:          # parts merged or rewritten: start over
            self._seen_parts, self._finished = set(), {}
        for p in sorted(parts - self._seen_parts):
            try:
                t = read_part(p, columns=["run_id", "status"])
            except FileNotFoundError:              # compacted away between listing and reading
                return self.finished_ids()
            self._finished.update(zip(t.column("run_id").to_pylist(), t.column("status").to_pylist()))
            self._seen_parts.add(p)
        return dict(self._finished)

    def run_id_of(self, prefix):
        """The run id (of a finished or failed run) that `prefix` starts, if exactly one does."""
        ids = {r for r in self.finished_ids() if r.startswith(prefix)}
        ids |= {r for r in self.failures() if r.startswith(prefix)}
        if len(ids) != 1:
            raise UserError(f"{'no run' if not ids else f'{len(ids)} runs'} match {prefix!r}", "run_id")
        return ids.pop()

    def done(self, rid, count_failed=True):
        """Whether run `rid` is stored now (finished, or failed when count_failed)."""
        return rid in self.finished_ids() or (count_failed and (self.root / "failures" / f"{rid}.json").exists())

    # -- a run's files (run_files.py), views (views.py), maintenance (maintenance.py) ------------
    def encode_run_files(self, rec):
        """A finished run's files as bytes, with their sha256 (run_files.RunBytes)."""
        return self.run_files.encode(rec)

    def write_run_files(self, files):
        """Put the files encode_run_files made in place (before the summary row naming them)."""
        files.write()

    def write_failure(self, rec):
        self.run_files.write_failure(rec)

    def failures(self):
        return self.run_files.failures() if self.exists() else {}

    def trajectory(self, rid):
        return self.run_files.trajectory(rid)

    def trajectory_columns(self, rid):
        return self.run_files.trajectory_columns(rid)

    def layers(self, rid):
        return self.run_files.layers(rid)

    def config(self, rid, complete=True):
        return self.run_files.config(rid, complete)

    def runs(self, with_failures=False):
        return views.runs(self, with_failures)

    def current(self):
        return views.current(self)

    def labels_of(self, rid):
        return views.labels_of(self, rid)

    def labels(self):
        """Every membership (run_id, study, variant), once each."""
        return views.labels(self)

    def tags(self):
        """(run_id, key, value, at): the latest value of each key of each run."""
        return views.tags(self)

    def verify(self):
        return verify_store(self)

    def compact(self, only=None, table="summary"):
        return maintenance.compact(self, only, table)

    def delete_rows(self, rids):
        return maintenance.delete_rows(self, rids)

    def merge_written(self):
        return maintenance.merge_written(self)
