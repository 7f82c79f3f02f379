"""A run's own files: its trajectory, layer table and config (written before its summary row,
which syncs them), or its failure record; read back by run_id.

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

import hashlib
import json

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from ..errors import UserError
from ..record.identity import physics
from .files import (
    RUN_ID,
    YAML_DUMPER,
    config_text,
    load_yaml,
    missing_keys,
    read_text,
    store_files,
    unreadable,
    write_bytes,
)


def parquet_bytes(table, **options):
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, **options)
    return sink.getvalue().to_pybytes()


def sha256(data):
    return hashlib.sha256(data).hexdigest()


class RunBytes:
    """A run's files encoded, not yet written: .digests (file -> sha256) for its summary row."""

    def __init__(self, files, run_id, out):
        self.files, self.run_id, self.out = files, run_id, out
        self.digests = {name: sha256(data) for name, (_, data) in out.items()}

    def write(self):
        """Into place, unsynced (the summary part that names them syncs them first)."""
        for path, data in self.out.values():
            write_bytes(path, data, fsync=False)
        self.files.unsynced = True


class RunFiles:
    """trajectories/<run_id>.parquet, layers/<run_id>.parquet, configs/<run_id>.yaml,
    failures/<run_id>.json of the store at `root`."""

    def __init__(self, root):
        self.root = root
        self.unsynced = False        # run files written since the store's last os.sync()

    def encode(self, rec):
        """The bytes of a finished run's trajectory, layer table and config, and their sha256
        (the summary row records them, verify checks them), as RunBytes; .write() puts them in place."""
        import numpy as np
        rid = rec.run_id
        columns = np.ascontiguousarray(rec.traj.T)     # one transpose, not a copy per column
        table = pa.Table.from_arrays([pa.array(c) for c in columns], names=rec.columns)
        # float time series: dictionary encoding and statistics buy nothing; byte-stream-split writes
        # faster than pyarrow's defaults and smaller; lz4 rather than zstd: less of the parent's CPU
        # for files barely larger (the parent writes every run, on a core the workers need;
        # benchmarks/results/2026-12-15.md has the measurements)
        out = {"trajectory": (self.path("trajectories", rid, ".parquet"),
                              parquet_bytes(table, compression="lz4", use_dictionary=False, write_statistics=False,
                                            column_encoding="BYTE_STREAM_SPLIT"))}
        if rec.layers is not None:
            lt = pa.Table.from_arrays([pa.array(c) for c in np.ascontiguousarray(rec.layers.T)],
                                      names=rec.layer_columns)
            out["layers"] = (self.path("layers", rid, ".parquet"), parquet_bytes(lt, compression="lz4"))
        out["config"] = (self.path("configs", rid, ".yaml"),
                         yaml.dump(config_text(rec.cfg, rec.digests), Dumper=YAML_DUMPER, sort_keys=True).encode())
        return RunBytes(self, rid, out)

    def path(self, directory, rid, suffix):
        """A run's file, by a run id that may come from the store's contents (a summary row): one
        that is not identity.run_id's 16 hex digits names no file (it could hold '../')."""
        if not RUN_ID.fullmatch(str(rid)):
            raise UserError(f"{str(rid)[:40]!r} is not a run id (16 hex digits); `lbexp verify` reports the rows "
                            "that hold one", "run_id")
        return self.root / directory / f"{rid}{suffix}"

    def write_failure(self, rec):
        body = {k: getattr(rec, k) for k in ("run_id", "error", "traceback")}
        body.update(started_at=rec.provenance["started_at"], host=rec.provenance["host"])
        body["cfg"] = physics(rec.cfg)
        body["digests"] = rec.digests
        write_bytes(self.root / "failures" / f"{rec.run_id}.json", json.dumps(body, indent=1).encode())

    def failures(self):
        """run_id -> the failure record of every run that raised."""
        out = {}
        for p in store_files(self.root / "failures", "*.json"):
            if not RUN_ID.fullmatch(p.stem):      # not a file lbexp writes (verify reports it): no run of ours
                continue
            try:
                out[p.stem] = json.loads(read_text(p))
            except (OSError, ValueError):
                out[p.stem] = {"run_id": p.stem, "error": "unreadable failure file"}
        return out

    def trajectory(self, rid):
        import pandas as pd
        return pd.DataFrame(self.trajectory_columns(rid), copy=False)

    def trajectory_columns(self, rid):
        """The stored trajectory as {column: numpy array}, in the file's order, without a DataFrame
        (a report reads hundreds, and pandas' conversion was most of the reading)."""
        path = self.path("trajectories", rid, ".parquet")
        if not path.exists():
            raise UserError(f"no trajectory stored for run {rid}", "run_id")
        try:
            table = pq.read_table(path)
        except (pa.ArrowException, OSError) as exc:
            raise unreadable(path, exc, "trajectory") from None
        _numbers(table, path, "trajectory")
        return {name: table.column(name).to_numpy() for name in table.column_names}

    def layers(self, rid):
        """The run's per-layer learning table (core/learning.py); runs stored before it have none."""
        path = self.path("layers", rid, ".parquet")
        if not path.exists():
            raise UserError(f"no layer table stored for run {rid} (runs stored before lbexp had them: "
                            "rerun with --force)", "run_id")
        try:
            table = pq.read_table(path)
        except (pa.ArrowException, OSError) as exc:
            raise unreadable(path, exc, "layer table") from None
        _numbers(table, path, "layer table")
        return table.to_pandas()

    def config(self, rid, complete=True):
        """The stored config of `rid`; complete=False accepts one lacking keys (migrate reads old layouts)."""
        path = self.path("configs", rid, ".yaml")
        if not path.exists():
            raise UserError(f"no config stored for run {rid}", "run_id")
        try:
            cfg = load_yaml(read_text(path))
        except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
            raise unreadable(path, exc, "config") from None
        if not isinstance(cfg, dict):
            raise unreadable(path, ValueError("not a mapping"), "config")
        missing = missing_keys(cfg) if complete else []
        if missing:      # cut short, yet still YAML: show and diff would print the missing keys as None
            raise unreadable(path, ValueError(f"lacks {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"),
                              "config")
        return cfg


def _numbers(table, path, kind):
    """A trajectory or layer table holds numbers only (lbexp writes float64): a column of another
    type (a crafted file) is the file's one-line error, not a traceback in diff, plot or a report."""
    for f in table.schema:
        if not (pa.types.is_floating(f.type) or pa.types.is_integer(f.type)):
            raise unreadable(path, ValueError(f"column {f.name} is {f.type}, not a number"), kind)
