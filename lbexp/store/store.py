"""The run store: Parquet tables, content-addressed by run_id, safe against kills and neighbours.

    DIR/LBEXP_STORE                 marks a store; holds its layout version (LAYOUT)
    DIR/summary/part-*.parquet      one row per finished run (ok or diverged); the commit point
    DIR/trajectories/<run_id>.parquet
    DIR/layers/<run_id>.parquet     per weight layer over time: ||d Phi / d V_j||, relative change (core/learning.py)
    DIR/configs/<run_id>.yaml       the physics config and the input files' digests
    DIR/failures/<run_id>.json      runs that raised: error and traceback (not in summary)
    DIR/labels/part-*.parquet       membership: (run_id, study, variant), one row per study a run is in
    DIR/tags/part-*.parquet         free-form labels: (run_id, key, value, at); the latest value wins
    DIR/claims/<run_id>             a run in flight (pid@host), so two sweeps never run one twice
    DIR/tune/studies.db             lbexp tune's Optuna studies (SQLite); tune/.lock while one is created
    DIR/tune/fair-<study>.json      a fair comparison's plan (lbexp tune experiment=fair_table1)
    DIR/.lock-claims                held while a claim of a dead process is removed

Labels are outside the run_id (identity.py): a sweep records the membership of every run of its
grid, those it skips as already stored too, so a run is computed once and may belong to any
number of studies. Labels are written before the runs they name (a kill leaves at most a
membership of a run not yet stored, which no join shows), and read back deduplicated.

Every file is written to '.tmp-<pid>-<uuid>-<name>' in its directory and renamed; readers skip
dot-files; temporaries of dead processes are removed when a writer opens the store. A summary
row is written only after its trajectory and config, so a row never points at nothing; a kill
loses at most runs whose rows were not yet flushed, and a rerun redoes exactly those.

Durability against a crash of the machine (not only of lbexp) is committed in groups, as a
database does: a run's trajectory and config are renamed into place unsynced (a kill cannot
tear them: the rename is atomic and the data is in the page cache), and one os.sync() before
each summary part makes every file written so far durable before the part that points at them;
the part itself, failures, labels and rewrites are fsynced one by one (benchmarks/README.md,
`overhead`, compares the two schemes).
"""

import contextlib
import datetime
import fcntl
import json
import os
import time
import uuid
from pathlib import Path

import psutil
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from ..errors import UserError
from ..record.columns import canonical, summary_schema, summary_table
from ..record.identity import physics
from . import maintenance, views
from .claims import Claims
from .files import (
    LABEL_SCHEMA,
    LAYOUT,
    MARKER,
    MERGED,
    PART_KINDS,
    REPLACES,
    SUBDIRS,
    TAG_SCHEMA,
    TMP,
    YAML_DUMPER,
    atomic_write,
    config_text,
    layout,
    missing_keys,
    read_part,
    store_files,
    unreadable,
    write_bytes,
)
from .tune_files import TuneFiles


class Store:
    def __init__(self, root, any_layout=False):
        self.root = Path(root)
        self._seen_parts, self._finished = set(), {}
        self._unsynced = False        # run files written since the last os.sync()
        self._replaced = {}           # merged part path -> the part names it replaces (parts are immutable)
        self.written = {t: [] for t in PART_KINDS}   # parts this Store object wrote, by table (tune merges its trials')
        self.claims = Claims(self.root, self.lock)   # runs in flight (claims.py)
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
        try:
            for d in SUBDIRS:
                (self.root / d).mkdir(parents=True, exist_ok=True)
            if not (self.root / MARKER).exists():
                write_bytes(self.root / MARKER, f"lbexp store layout {LAYOUT}\n".encode())
        except OSError as exc:
            raise UserError(f"cannot create the store at {self.root}: {exc.strerror}", "--store") from None
        for d in SUBDIRS:       # temporaries of processes of this host that no longer run
            for p in (self.root / d).glob(f"{TMP}*"):
                if not psutil.pid_exists(int(p.name[len(TMP):].split("-", 1)[0])):
                    p.unlink(missing_ok=True)
        self.claims.clean()
        maintenance.finish_merges(self)
        return self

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

    def write_run_files(self, rec):
        """Trajectory and config of a finished run (before its summary row, which syncs them)."""
        import numpy as np
        rid = rec["run_id"]
        columns = np.ascontiguousarray(rec["traj"].T)     # one transpose, not a copy per column
        table = pa.Table.from_arrays([pa.array(c) for c in columns], names=rec["columns"])
        # float time series: dictionary encoding and statistics buy nothing; byte-stream-split writes
        # faster than pyarrow's defaults and smaller; lz4 rather than zstd: less of the parent's CPU
        # for files barely larger (the parent writes every run, on a core the workers need;
        # benchmarks/results/2026-12-15.md has the measurements)
        atomic_write(self.root / "trajectories" / f"{rid}.parquet",
                     lambda p: pq.write_table(table, p, compression="lz4", use_dictionary=False,
                                              write_statistics=False, column_encoding="BYTE_STREAM_SPLIT"),
                     fsync=False)
        if rec.get("layers") is not None:
            lt = pa.Table.from_arrays([pa.array(c) for c in np.ascontiguousarray(rec["layers"].T)],
                                      names=rec["layer_columns"])
            atomic_write(self.root / "layers" / f"{rid}.parquet", lambda p: pq.write_table(lt, p, compression="lz4"),
                         fsync=False)
        write_bytes(self.root / "configs" / f"{rid}.yaml",
                     yaml.dump(config_text(rec["cfg"], rec["digests"]), Dumper=YAML_DUMPER, sort_keys=True).encode(),
                     fsync=False)
        self._unsynced = True

    def write_failure(self, rec):
        body = {k: rec.get(k) for k in ("run_id", "error", "traceback")}
        body.update(started_at=rec["provenance"]["started_at"], host=rec["provenance"]["host"])
        body["cfg"] = physics(rec["cfg"])
        body["digests"] = rec["digests"]
        write_bytes(self.root / "failures" / f"{rec['run_id']}.json", json.dumps(body, indent=1).encode())

    def write_summary(self, rows):
        """Append rows as one new part file (the commit point of those runs): dicts, or the one-row
        tables summary_table made of them (a sweep converts each row as it arrives, to check it)."""
        if not rows:
            return
        table = pa.concat_tables(rows) if isinstance(rows[0], pa.Table) else summary_table(rows)
        if self._unsynced:            # the rows' run files are durable before the rows are
            os.sync()
            self._unsynced = False
        path = self._new_part_path()
        atomic_write(path, lambda p: pq.write_table(table, p, compression="zstd"))
        self.written["summary"].append(path)
        for rid in table.column("run_id").to_pylist():
            (self.root / "failures" / f"{rid}.json").unlink(missing_ok=True)

    def _new_part_path(self, suffix="", table="summary"):
        return self.root / table / f"part-{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:12]}{suffix}.parquet"

    def add_labels(self, rows):
        """Record memberships [(run_id, study, variant)] not recorded yet; returns how many were new."""
        have = set(map(tuple, self.labels().itertuples(index=False)))
        new = sorted(set(rows) - have)
        if new:
            table = pa.Table.from_pylist([dict(zip(LABEL_SCHEMA.names, r)) for r in new], schema=LABEL_SCHEMA)
            path = self._new_part_path(table="labels")
            atomic_write(path, lambda p: pq.write_table(table, p))
            self.written["labels"].append(path)
        return len(new)

    def add_tags(self, rows):
        """Record tags [(run_id, key, value)]; a later value of the same key replaces an earlier one."""
        if not rows:
            return
        # microseconds: two tag commands within a second must still order (the latest value wins)
        at = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="microseconds")
        table = pa.Table.from_pylist([{"run_id": r, "key": k, "value": v, "at": at} for r, k, v in rows],
                                     schema=TAG_SCHEMA)
        path = self._new_part_path(table="tags")
        atomic_write(path, lambda p: pq.write_table(table, p))
        self.written["tags"].append(path)

    def lock(self, name=".lock"):
        """An exclusive lock, held while the returned file is open: the store's, for rewrites
        (compact, delete), or another one by name (CLAIMS_LOCK)."""
        fh = open(self.root / name, "a+")
        fcntl.flock(fh, fcntl.LOCK_EX)
        return fh

    def _write_merged(self, table, replaced, suffix, name="summary"):
        """Write `table` as a new part that replaces the parts `replaced` (MERGED, REPLACES), then
        remove them: a kill between the two leaves a store that reads right and the next writer tidies."""
        meta = {**(table.schema.metadata or {}), REPLACES: json.dumps([p.name for p in replaced]).encode()}
        table = table.replace_schema_metadata(meta)
        path = self._new_part_path(suffix, table=name)
        atomic_write(path, lambda p: pq.write_table(table, p, compression="zstd"))
        for p in replaced:
            p.unlink(missing_ok=True)
        return path

    def delete_rows(self, rids):
        """Remove the summary rows of `rids` (for --force), rewriting only the parts that hold them."""
        rids = set(rids)
        if not rids:
            return
        with self.lock():
            maintenance.finish_merges(self)
            for part in self.parts():
                t = read_part(part)
                keep = [r not in rids for r in t.column("run_id").to_pylist()]
                if all(keep):
                    continue
                kept = t.filter(pa.array(keep))
                if kept.num_rows:      # under a new name, so readers caching part names see the change
                    self._write_merged(kept, [part], "-rewrite")
                else:
                    part.unlink()

    # -- reading --------------------------------------------------------------------------------
    def exists(self):
        return (self.root / MARKER).exists()

    def _all_parts(self, table):
        return sorted(p for p in (self.root / table).glob("part-*.parquet"))

    def _replaces(self, part):
        """The part names a merged part replaces (none for an ordinary part, or one unreadable or gone)."""
        if not part.stem.endswith(MERGED):
            return ()
        key = str(part)
        if key not in self._replaced:
            try:
                meta = pq.read_schema(part).metadata or {}
                self._replaced[key] = tuple(json.loads(meta.get(REPLACES, b"[]")))
            except FileNotFoundError:
                return ()
            except (pa.ArrowException, OSError, ValueError):
                return ()        # its reader names it as corrupt
        return self._replaced[key]

    def parts(self, table="summary"):
        """The table's live parts: not those a merged part present replaces (a kill mid-compact)."""
        found = self._all_parts(table)
        gone = {name for p in found for name in self._replaces(p)}
        return [p for p in found if p.name not in gone]

    def _read_table(self, table, schema):
        import pandas as pd
        parts = self.parts(table) if self.exists() else []
        if not parts:
            return pd.DataFrame({f.name: pd.Series(dtype=object) for f in schema})
        tables = []
        for p in parts:
            t = read_part(p)
            if t.schema.names != schema.names:
                raise unreadable(p, ValueError(f"columns {t.schema.names}, not {schema.names}"), PART_KINDS[table])
            tables.append(t.cast(schema))
        return pa.concat_tables(tables).to_pandas()

    def labels(self):
        """Every membership (run_id, study, variant), once each."""
        return self._read_table("labels", LABEL_SCHEMA).drop_duplicates(ignore_index=True)

    def tags(self):
        """(run_id, key, value, at): the latest value of each key of each run."""
        t = self._read_table("tags", TAG_SCHEMA).sort_values("at", kind="stable")
        return t.drop_duplicates(["run_id", "key"], keep="last", ignore_index=True)

    def summary(self, columns=None):
        import pandas as pd
        parts = self.parts() if self.exists() else []
        if not parts:
            return pd.DataFrame({f.name: pd.Series(dtype=f.type.to_pandas_dtype()) for f in summary_schema()})
        # parts written before a column was added lack it: those rows read as null there; a part
        # written before a column was renamed has it under its old name (columns.ALIASES)
        tables = [read_part(p, columns=columns) for p in parts]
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

    def resolve(self, prefix):
        """The run id (of a finished or failed run) that `prefix` starts, if exactly one does."""
        ids = {r for r in self.finished_ids() if r.startswith(prefix)}
        ids |= {r for r in self.failures() if r.startswith(prefix)}
        if len(ids) != 1:
            raise UserError(f"{'no run' if not ids else f'{len(ids)} runs'} match {prefix!r}", "run_id")
        return ids.pop()

    def done(self, rid, count_failed=True):
        """Whether run `rid` is stored now (finished, or failed when count_failed)."""
        return rid in self.finished_ids() or (count_failed and (self.root / "failures" / f"{rid}.json").exists())

    def failures(self):
        out = {}
        if self.exists():
            for p in store_files(self.root / "failures", "*.json"):
                try:
                    out[p.stem] = json.loads(p.read_text())
                except (OSError, ValueError):
                    out[p.stem] = {"run_id": p.stem, "error": "unreadable failure file"}
        return out

    def trajectory(self, rid):
        import pandas as pd
        path = self.root / "trajectories" / f"{rid}.parquet"
        if not path.exists():
            raise UserError(f"no trajectory stored for run {rid}", "run_id")
        try:
            return pd.read_parquet(path)
        except (pa.ArrowException, OSError) as exc:
            raise unreadable(path, exc, "trajectory") from None

    def layers(self, rid):
        """The run's per-layer learning table (core/learning.py); runs stored before it have none."""
        import pandas as pd
        path = self.root / "layers" / f"{rid}.parquet"
        if not path.exists():
            raise UserError(f"no layer table stored for run {rid} (runs stored before lbexp had them: "
                            "rerun with --force)", "run_id")
        try:
            return pd.read_parquet(path)
        except (pa.ArrowException, OSError) as exc:
            raise unreadable(path, exc, "layer table") from None

    def config(self, rid, complete=True):
        """The stored config of `rid`; complete=False accepts one lacking keys (migrate reads old layouts)."""
        path = self.root / "configs" / f"{rid}.yaml"
        if not path.exists():
            raise UserError(f"no config stored for run {rid}", "run_id")
        try:
            cfg = yaml.safe_load(path.read_text())
        except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
            raise unreadable(path, exc, "config") from None
        if not isinstance(cfg, dict):
            raise unreadable(path, ValueError("not a mapping"), "config")
        missing = missing_keys(cfg) if complete else []
        if missing:      # cut short, yet still YAML: show and diff would print the missing keys as None
            raise unreadable(path, ValueError(f"lacks {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"),
                              "config")
        return cfg

    # -- views and maintenance (views.py, maintenance.py) ---------------------------------------
    def runs(self, with_failures=False):
        return views.runs(self, with_failures)

    def current(self):
        return views.current(self)

    def labels_of(self, rid):
        return views.labels_of(self, rid)

    def verify(self):
        return maintenance.verify(self)

    def compact(self, only=None, table="summary"):
        return maintenance.compact(self, only, table)

    def merge_written(self):
        return maintenance.merge_written(self)
