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
import re
import socket
import time
import uuid
from pathlib import Path

import psutil
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from .. import NUMERICS_VERSION
from ..errors import UserError
from ..record.columns import STATUSES, canonical, summary_schema, summary_table
from ..record.identity import physics

SUBDIRS = ("summary", "trajectories", "layers", "configs", "failures", "labels", "tags", "claims")
MARKER = "LBEXP_STORE"
LAYOUT = 2          # 1: study and variant hashed into run ids, files by path (before lbexp migrate)
LABEL_SCHEMA = pa.schema([("run_id", pa.string()), ("study", pa.string()), ("variant", pa.string())])
TAG_SCHEMA = pa.schema([("run_id", pa.string()), ("key", pa.string()), ("value", pa.string()),
                        ("at", pa.string())])
TMP = ".tmp-"
HOST = socket.gethostname()
CLAIMS_LOCK = ".lock-claims"   # held only while removing stale claims
CLAIM_WRITE_S = 60.0           # an unwritten claim older than this was left by a process that died
# A part that merges or rewrites others (compact, delete_rows) names them in its Parquet metadata:
# from the instant it is renamed into place, readers skip the parts it names, so a kill before they
# are removed shows no run twice; the next writer removes them (Store.finish_merges)
MERGED = ("-compact", "-rewrite")
REPLACES = b"lbexp.replaces"
YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)   # libyaml when PyYAML has it


def atomic_write(path, write, fsync=True):
    """Call write(tmp_path), fsync (unless the caller syncs later), rename onto `path`."""
    path = Path(path)
    tmp = path.with_name(f"{TMP}{os.getpid()}-{uuid.uuid4().hex[:8]}-{path.name}")
    try:
        write(tmp)
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_bytes(path, data, fsync=True):
    atomic_write(path, lambda p: Path(p).write_bytes(data), fsync)


def _unreadable(path, exc, what):
    first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    first = re.sub(r"Could not open Parquet input source '[^']*': ", "", first)    # the path, said already
    fix = {"summary part": "restore it, or move it out of the store and the next sweep runs its runs again",
           "labels part": "restore it, or move it out of the store and run the sweeps that recorded its studies again",
           "tags part": "restore it, or move it out of the store and tag the runs again"}.get(
        what, "restore it, or run the sweep that made it again with --force")
    return UserError(f"{path} is not a readable {what} ({type(exc).__name__}: {first}); `lbexp verify` lists "
                     f"every such file: {fix}", "--store")


def _files(directory, pattern):
    """The store's files in `directory`, sorted: not its temporaries (pathlib's glob, unlike a
    shell's, matches dot-files), which a writer killed mid-write leaves until the next one."""
    return sorted(p for p in directory.glob(pattern) if not p.name.startswith("."))


PART_KINDS = {"summary": "summary part", "labels": "labels part", "tags": "tags part"}


def read_part(path, columns=None):
    """A part (summary, labels or tags) as a pyarrow Table; a corrupt part is a UserError naming it
    and its kind (never skipped silently: its rows would vanish from every report). A part gone
    meanwhile stays FileNotFoundError, which readers racing a compaction handle."""
    try:
        return pq.read_table(path, columns=columns)
    except FileNotFoundError:
        raise
    except (pa.ArrowException, OSError) as exc:
        raise _unreadable(path, exc, PART_KINDS.get(Path(path).parent.name, "summary part")) from None


def stored_keys():
    """The dotted keys every stored config (configs/<run_id>.yaml) holds: the schema's physics
    leaves, less the keys of NEUTRAL (a config stored before them lacks them), and `digests`."""
    import dataclasses

    from ..config.schema import Config
    from ..record.identity import LABELS, NEUTRAL, NOT_HASHED, NOT_HASHED_KEYS

    def leaves(cls, prefix):
        for f in dataclasses.fields(cls):
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else None
            if dataclasses.is_dataclass(default):
                yield from leaves(type(default), prefix + f.name + ".")
            else:
                yield prefix + f.name
    skip = {".".join(k) for k in NEUTRAL} | {".".join(k) for k in NOT_HASHED_KEYS}
    keys = [k for k in leaves(Config, "") if k.split(".")[0] not in NOT_HASHED + LABELS and k not in skip]
    return keys + ["digests"]


def missing_keys(cfg):
    """The keys stored_keys() names that a stored config lacks (one cut short, or edited)."""
    out = []
    for key in stored_keys():
        node = cfg
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                out.append(key)
                break
            node = node[part]
    return out


def layout(root):
    """The layout version of the store at `root` (1 for a marker written before versions)."""
    text = (Path(root) / MARKER).read_text().strip()
    return int(text.split()[-1]) if text else 1


class Store:
    def __init__(self, root, any_layout=False):
        self.root = Path(root)
        self._seen_parts, self._finished = set(), {}
        self._unsynced = False        # run files written since the last os.sync()
        self._replaced = {}           # merged part path -> the part names it replaces (parts are immutable)
        self.written = {t: [] for t in PART_KINDS}   # parts this Store object wrote, by table (tune merges its trials')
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
                _write_bytes(self.root / MARKER, f"lbexp store layout {LAYOUT}\n".encode())
        except OSError as exc:
            raise UserError(f"cannot create the store at {self.root}: {exc.strerror}", "--store") from None
        self.clean_orphans()
        self.finish_merges()
        return self

    def finish_merges(self):
        """Remove the parts a merged part replaces that a killed compact or delete left behind."""
        for table in ("summary", "labels", "tags"):
            for part in self._all_parts(table):
                for name in self._replaces(part):
                    (part.parent / name).unlink(missing_ok=True)

    def clean_orphans(self):
        """Remove temporaries and claims left by processes of this host that no longer run."""
        for d in SUBDIRS:
            for p in (self.root / d).glob(f"{TMP}*"):
                pid = int(p.name[len(TMP):].split("-", 1)[0])
                if not psutil.pid_exists(pid):
                    p.unlink(missing_ok=True)
        for p in (self.root / "claims").glob("*"):
            if not p.name.startswith(TMP):
                self._remove_if_stale(p)

    def _claim_state(self, path):
        """'gone', 'stale' (its owner is a dead process of this host) or 'live'."""
        try:
            text = path.read_text()
            age = time.time() - path.stat().st_mtime
        except FileNotFoundError:
            return "gone"
        except OSError:
            return "live"
        pid, at, host = text.partition("@")
        if not at or not pid.isdigit():
            # created (O_EXCL) but its owner not yet written in: a claim in the making, unless
            # it has stayed so far longer than any owner takes to write a line
            return "stale" if age > CLAIM_WRITE_S else "live"
        # a zombie (exited, not reaped) still exists: its claims stay live until it is reaped
        return "stale" if host == HOST and not psutil.pid_exists(int(pid)) else "live"

    def _remove_if_stale(self, path):
        """Remove a stale claim; True if `path` is now free.

        Only a stale claim is removed, and under a lock: a claim can be created only where none
        exists, so the stale file read here is still the one removed, unless a second remover
        removed it and a third process claimed the run meanwhile (the lock rules that out). A
        claim found gone is left to whoever creates it first (O_EXCL)."""
        with self.lock(CLAIMS_LOCK):
            state = self._claim_state(path)
            if state == "stale":
                path.unlink(missing_ok=True)
            return state != "live"

    def _create_claim(self, path):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return False
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}@{HOST}")
        return True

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

    def claim(self, rid):
        """True if this process now owns run `rid` (no other live process is running it)."""
        path = self.root / "claims" / rid
        return self._create_claim(path) or (self._remove_if_stale(path) and self._create_claim(path))

    def in_flight(self, rid):
        """Whether a live process holds the claim of run `rid` (it is being computed)."""
        return self._claim_state(self.root / "claims" / rid) == "live"

    def release(self, rids):
        for rid in rids:
            (self.root / "claims" / rid).unlink(missing_ok=True)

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
        _write_bytes(self.root / "configs" / f"{rid}.yaml",
                     yaml.dump(config_text(rec["cfg"], rec["digests"]), Dumper=YAML_DUMPER, sort_keys=True).encode(),
                     fsync=False)
        self._unsynced = True

    def write_failure(self, rec):
        body = {k: rec.get(k) for k in ("run_id", "error", "traceback")}
        body.update(started_at=rec["provenance"]["started_at"], host=rec["provenance"]["host"])
        body["cfg"] = physics(rec["cfg"])
        body["digests"] = rec["digests"]
        _write_bytes(self.root / "failures" / f"{rec['run_id']}.json", json.dumps(body, indent=1).encode())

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
            self.finish_merges()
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

    # -- lbexp tune's files ----------------------------------------------------------------------
    TUNE = "tune"
    STUDIES_DB = "studies.db"

    def tune_dir(self, create=False):
        """STORE/tune, where lbexp tune keeps its studies and plans (created when asked)."""
        d = self.root / self.TUNE
        if d.exists() and not d.is_dir():
            raise UserError(f"{d} is a file, where lbexp keeps its studies; move it away", "--store")
        if create:
            try:
                d.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UserError(f"cannot create {d}: {exc.strerror}", "--store") from None
        return d

    def studies_db(self, create=False):
        """The SQLite file of lbexp tune's Optuna studies."""
        db = self.tune_dir(create) / self.STUDIES_DB
        if db.exists() and not db.is_file():
            raise UserError(f"{db} is not a file; move it away (lbexp keeps its studies there)", "--store")
        return db

    def plan_path(self, study):
        """The fair comparison plan of `study` (a label checked to be a safe file name)."""
        return self.tune_dir() / f"fair-{study}.json"

    def write_plan(self, study, plan):
        self.tune_dir(create=True)
        _write_bytes(self.plan_path(study), (json.dumps(plan, indent=1, default=float) + "\n").encode())

    def read_plan(self, study):
        """The plan `lbexp tune experiment=fair_table1` wrote for `study`; None if there is none."""
        path = self.plan_path(study)
        if not path.exists():
            return None
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise UserError(f"{path} is not a readable plan ({exc}); run lbexp tune experiment=fair_table1 again",
                            "--study") from None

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
                raise _unreadable(p, ValueError(f"columns {t.schema.names}, not {schema.names}"), PART_KINDS[table])
            tables.append(t.cast(schema))
        return pa.concat_tables(tables).to_pandas()

    def labels(self):
        """Every membership (run_id, study, variant), once each."""
        return self._read_table("labels", LABEL_SCHEMA).drop_duplicates(ignore_index=True)

    def tags(self):
        """(run_id, key, value, at): the latest value of each key of each run."""
        t = self._read_table("tags", TAG_SCHEMA).sort_values("at", kind="stable")
        return t.drop_duplicates(["run_id", "key"], keep="last", ignore_index=True)

    def labels_of(self, rid):
        """{'studies': [{'study', 'variant'}, ...], 'tags': {key: value}} of one run."""
        lab = self.labels()
        lab = lab[lab["run_id"] == rid]
        tags = self.tags()
        tags = tags[tags["run_id"] == rid]
        return {"studies": [{"study": s, "variant": v} for s, v in zip(lab["study"], lab["variant"])],
                "tags": dict(zip(tags["key"], tags["value"]))}

    def runs(self, with_failures=False):
        """The summary joined with the labels: one row per (run, study membership), with the
        columns study and variant, and a column tag.KEY per tag key. A run in no study (made
        through the API) appears once, with study and variant null. with_failures adds the failed
        runs (status 'failed', their config columns and error)."""
        import pandas as pd
        df = self.summary()
        if with_failures:
            fails = self.failures()
            if fails:   # failed runs have no summary row; their configs still give every config column
                from ..record.columns import flatten
                fdf = pd.DataFrame([{"run_id": k, "status": "failed", **flatten(v.get("cfg") or {}),
                                     "error": v.get("error")} for k, v in fails.items()])
                df = pd.concat([df, fdf], ignore_index=True)
        df = df.merge(self.labels(), on="run_id", how="left")
        tags = self.tags()
        if len(tags):
            wide = tags.pivot(index="run_id", columns="key", values="value")
            wide.columns = [f"tag.{k}" for k in wide.columns]
            df = df.merge(wide, left_on="run_id", right_index=True, how="left")
        return df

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

    def current(self):
        """(runs() rows of this NUMERICS_VERSION, number of rows of earlier versions left out).

        An upgrade that changes the numerics changes every run_id, so a sweep run again beside old
        results stores each configuration twice; reports must not pool the two.
        """
        df = self.runs()
        keep = df["numerics"] == str(NUMERICS_VERSION)
        return df[keep], int((~keep).sum())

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
            for p in _files(self.root / "failures", "*.json"):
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
            raise _unreadable(path, exc, "trajectory") from None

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
            raise _unreadable(path, exc, "layer table") from None

    def config(self, rid, complete=True):
        """The stored config of `rid`; complete=False accepts one lacking keys (migrate reads old layouts)."""
        path = self.root / "configs" / f"{rid}.yaml"
        if not path.exists():
            raise UserError(f"no config stored for run {rid}", "run_id")
        try:
            cfg = yaml.safe_load(path.read_text())
        except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
            raise _unreadable(path, exc, "config") from None
        if not isinstance(cfg, dict):
            raise _unreadable(path, ValueError("not a mapping"), "config")
        missing = missing_keys(cfg) if complete else []
        if missing:      # cut short, yet still YAML: show and diff would print the missing keys as None
            raise _unreadable(path, ValueError(f"lacks {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"),
                              "config")
        return cfg

    # -- maintenance ----------------------------------------------------------------------------
    def verify(self):
        """List of problems (empty when the store is sound)."""
        problems = []
        if not self.exists():
            return [f"{self.root}: not an lbexp store"]
        ids, torn = [], False
        want = summary_schema()
        for part in self.parts():
            try:
                t = pq.read_table(part)
                ids += t.column("run_id").to_pylist()
                bad = set(t.column("status").to_pylist()) - set(STATUSES)
                if bad:
                    problems.append(f"{part}: unknown status {sorted(bad)}")
                for f in t.schema:
                    name = canonical(f.name)
                    if name in want.names and not _castable(f.type, want.field(name).type):
                        problems.append(f"{part}: column {name} is {f.type}, not {want.field(name).type}")
            except Exception as exc:
                torn = True
                problems.append(f"{part}: unreadable ({type(exc).__name__}: {str(exc).splitlines()[0]})")
        for table, schema in (("labels", LABEL_SCHEMA), ("tags", TAG_SCHEMA)):
            for part in self.parts(table):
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
            tp = self.root / "trajectories" / f"{r}.parquet"
            cp = self.root / "configs" / f"{r}.yaml"
            if not tp.exists():
                problems.append(f"run {r}: trajectory missing ({tp})")
            if not cp.exists():
                problems.append(f"run {r}: config missing ({cp})")
        for tp in _files(self.root / "trajectories", "*.parquet") + _files(self.root / "layers", "*.parquet"):
            try:
                pq.read_metadata(tp)
            except Exception as exc:
                problems.append(f"{tp}: unreadable ({type(exc).__name__})")
        for cp in _files(self.root / "configs", "*.yaml"):
            try:
                cfg = yaml.safe_load(cp.read_text())
                if not isinstance(cfg, dict):
                    problems.append(f"{cp}: not a config mapping")
                elif missing_keys(cfg):
                    problems.append(f"{cp}: config lacks {', '.join(missing_keys(cfg))}")
            except Exception as exc:
                problems.append(f"{cp}: unreadable ({type(exc).__name__})")
        if torn:      # the unreadable part's runs are unknown: their intact files are not orphans
            problems.append("orphans not checked: a summary part is unreadable, so the runs it held are unknown")
            return problems
        # run files with no summary row: a sweep killed between writing them and its next commit
        # left them (harmless: a rerun of the run replaces them), unless a live sweep is about to commit
        for d, suffix in (("trajectories", ".parquet"), ("layers", ".parquet"), ("configs", ".yaml")):
            for fp in _files(self.root / d, f"*{suffix}"):
                rid = fp.name[:-len(suffix)]
                if rid not in seen and self._claim_state(self.root / "claims" / rid) != "live":
                    problems.append(f"{fp}: orphan, no summary row names run {rid} (left by a killed sweep; "
                                    f"rerunning its configuration replaces it, or delete the file)")
        for fp in _files(self.root / "failures", "*.json"):
            try:
                json.loads(fp.read_text())
            except Exception:
                problems.append(f"{fp}: unreadable")
        return problems

    def compact(self, only=None, table="summary"):
        """Merge the table's parts (all, or those of `only` still live) into one; the rows read back
        unchanged. Crash-safe: a kill at any instant leaves each run once (MERGED). Returns (before, after)."""
        with self.lock():
            self.finish_merges()
            parts = self.parts(table)
            n = len(parts)
            if only is not None:
                keep = {str(p) for p in only}
                parts = [p for p in parts if str(p) in keep]
            if len(parts) <= 1:
                return n, n
            merged = pa.concat_tables([read_part(p) for p in parts], promote_options="default")
            path = self._write_merged(merged, parts, "-compact", table)
            self.written[table] = [p for p in self.written[table] if str(p) not in {str(q) for q in parts}] + [path]
            return n, n - len(parts) + 1

    def merge_written(self):
        """Merge the parts this Store object wrote, table by table (a tuner's trials: one part each)."""
        for table, parts in self.written.items():
            if len(parts) > 1:
                self.compact(only=list(parts), table=table)


def _castable(have, want):
    """Whether a stored column's type reads as the schema's (a null column of an old part does)."""
    return have == want or pa.types.is_null(have) or (pa.types.is_integer(have) and pa.types.is_integer(want)) \
        or (pa.types.is_floating(want) and (pa.types.is_integer(have) or pa.types.is_floating(have)))


def config_text(cfg, digests):
    """What configs/<run_id>.yaml holds: the physics config and the digests of its input files."""
    return {**physics(cfg), "digests": dict(digests)}
