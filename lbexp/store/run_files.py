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

import json

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from ..errors import UserError
from ..record.identity import physics
from .files import YAML_DUMPER, atomic_write, config_text, load_yaml, missing_keys, store_files, unreadable, write_bytes


class RunFiles:
    """trajectories/<run_id>.parquet, layers/<run_id>.parquet, configs/<run_id>.yaml,
    failures/<run_id>.json of the store at `root`."""

    def __init__(self, root):
        self.root = root
        self.unsynced = False        # run files written since the store's last os.sync()

    def write(self, rec):
        """Trajectory and config of a finished run (before its summary row, which syncs them)."""
        import numpy as np
        rid = rec.run_id
        columns = np.ascontiguousarray(rec.traj.T)     # one transpose, not a copy per column
        table = pa.Table.from_arrays([pa.array(c) for c in columns], names=rec.columns)
        # float time series: dictionary encoding and statistics buy nothing; byte-stream-split writes
        # faster than pyarrow's defaults and smaller; lz4 rather than zstd: less of the parent's CPU
        # for files barely larger (the parent writes every run, on a core the workers need;
        # benchmarks/results/2026-12-15.md has the measurements)
        atomic_write(self.root / "trajectories" / f"{rid}.parquet",
                     lambda p: pq.write_table(table, p, compression="lz4", use_dictionary=False,
                                              write_statistics=False, column_encoding="BYTE_STREAM_SPLIT"),
                     fsync=False)
        if rec.layers is not None:
            lt = pa.Table.from_arrays([pa.array(c) for c in np.ascontiguousarray(rec.layers.T)],
                                      names=rec.layer_columns)
            atomic_write(self.root / "layers" / f"{rid}.parquet", lambda p: pq.write_table(lt, p, compression="lz4"),
                         fsync=False)
        write_bytes(self.root / "configs" / f"{rid}.yaml",
                     yaml.dump(config_text(rec.cfg, rec.digests), Dumper=YAML_DUMPER, sort_keys=True).encode(),
                     fsync=False)
        self.unsynced = True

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
            cfg = load_yaml(path.read_text())
        except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
            raise unreadable(path, exc, "config") from None
        if not isinstance(cfg, dict):
            raise unreadable(path, ValueError("not a mapping"), "config")
        missing = missing_keys(cfg) if complete else []
        if missing:      # cut short, yet still YAML: show and diff would print the missing keys as None
            raise unreadable(path, ValueError(f"lacks {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"),
                              "config")
        return cfg
