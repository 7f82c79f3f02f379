"""The store's files: the layout, atomic writes, part files and what a stored config holds.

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

Every file is written to '.tmp-<pid>-<uuid>-<name>' in its directory and renamed; readers skip
dot-files; temporaries of dead processes are removed when a writer opens the store. A part that
merges or rewrites others names them in its Parquet metadata (MERGED, REPLACES).
"""

import json
import os
import re
import socket
import stat
import uuid
from functools import lru_cache
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from ..errors import UserError
from ..record.identity import physics

SUBDIRS = ("summary", "trajectories", "layers", "configs", "failures", "labels", "tags", "claims")
MARKER = "LBEXP_STORE"
LAYOUT = 2          # 1: study and variant hashed into run ids, files by path (before lbexp migrate)
LABEL_SCHEMA = pa.schema([("run_id", pa.string()), ("study", pa.string()), ("variant", pa.string())])
TAG_SCHEMA = pa.schema([("run_id", pa.string()), ("key", pa.string()), ("value", pa.string()),
                        ("at", pa.string())])
TMP = ".tmp-"
# every directory lbexp writes into: a symbolic link among them would take writes (and the removal of
# stale claims) outside the store, so a writer refuses it and verify reports it (links_out)
WRITTEN_DIRS = SUBDIRS + ("tune",)

HOST = socket.gethostname()
# the names lbexp itself writes: a temporary '.tmp-<pid>-<8 hex>-<name>', a table part; a name read from
# a store (a merged part's metadata, a temporary's pid) is trusted only if it is one of these
TMP_NAME = re.compile(r"\.tmp-(\d{1,10})-[0-9a-f]{8}-.+")
PART_NAME = re.compile(r"part-[A-Za-z0-9_.-]+\.parquet")
RUN_ID = re.compile(r"[0-9a-f]{16}")     # identity.run_id's: what a run's file names are built of


def links_out(root):
    """The store's directories that are symbolic links, or exist and are not directories, each with
    what it is: [(path, why)]. Nothing below them is looked at."""
    out = []
    for d in WRITTEN_DIRS:
        p = Path(root) / d
        if p.is_symlink():
            out.append((p, f"a symbolic link (to {os.readlink(p)})"))
        elif p.exists() and not p.is_dir():
            out.append((p, "not a directory"))
    return out


def tmp_owner(name):
    """The pid of the process that writes the temporary `name`; None for a name lbexp does not write."""
    m = TMP_NAME.fullmatch(name)
    return int(m.group(1)) if m else None
# A part that merges or rewrites others (compact, delete_rows) names them in its Parquet metadata:
# from the instant it is renamed into place, readers skip the parts it names, so a kill before they
# are removed shows no run twice; the next writer removes them (maintenance.finish_merges)
MERGED = ("-compact", "-rewrite")
REPLACES = b"lbexp.replaces"
YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)   # libyaml when PyYAML has it
YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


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


def write_bytes(path, data, fsync=True):
    atomic_write(path, lambda p: Path(p).write_bytes(data), fsync)


def unreadable(path, exc, what):
    first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    first = re.sub(r"Could not open Parquet input source '[^']*': ", "", first)    # the path, said already
    fix = {"summary part": "restore it, or move it out of the store and the next sweep runs its runs again",
           "labels part": "restore it, or move it out of the store and run the sweeps that recorded its studies again",
           "tags part": "restore it, or move it out of the store and tag the runs again"}.get(
        what, "restore it, or run the sweep that made it again with --force")
    return UserError(f"{path} is not a readable {what} ({type(exc).__name__}: {first}); `lbexp verify` lists "
                     f"every such file: {fix}", "--store")


def store_files(directory, pattern):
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
        raise unreadable(path, exc, PART_KINDS.get(Path(path).parent.name, "summary part")) from None


@lru_cache(maxsize=1)
def stored_keys():
    """The dotted keys every stored config (configs/<run_id>.yaml) holds: the summary's config
    columns (the schema's physics leaves) less solver.batch and the keys of NEUTRAL (a config
    stored before them lacks them), and `digests`."""
    from ..record.columns import config_columns
    from ..record.identity import NEUTRAL, NOT_HASHED_KEYS
    skip = {".".join(k) for k in NEUTRAL} | {".".join(k) for k in NOT_HASHED_KEYS}
    return tuple(k for k, _ in config_columns() if k not in skip) + ("digests",)


# the largest small file lbexp reads from a store (a config, a failure record, a plan, the marker):
# it writes a few kB; a sparse file of gigabytes would be read whole
MAX_TEXT_BYTES = 4 * 2 ** 20


def read_text(path, cap=MAX_TEXT_BYTES):
    """The text of a small store file: only a regular file is opened (a FIFO blocked ls, verify and
    show forever, a device never ends), its size checked before a byte is read. OSError otherwise."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        raise OSError(f"{path} is not a regular file")
    if st.st_size > cap:
        raise OSError(f"{path} holds {st.st_size} bytes, more than the {cap} a store file lbexp writes holds")
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)     # a file swapped for a FIFO since the stat: no block
    with os.fdopen(fd, "rb") as fh:
        data = fh.read(cap + 1)
    if len(data) > cap:
        raise OSError(f"{path} grew past {cap} bytes while read")
    return data.decode()


def load_yaml(text):
    """A stored YAML file's content, by libyaml where PyYAML has it (YAML_DUMPER's twin: the pure
    Python loader takes most of `lbexp verify`'s time on a large store). An alias is refused: lbexp
    never writes one, and a 2 kB alias bomb expands to gigabytes (the events are scanned only where
    an anchor or alias character appears at all)."""
    if ("&" in text or "*" in text) and any(isinstance(e, yaml.AliasEvent) for e in yaml.parse(text, Loader=YAML_LOADER)):
        raise yaml.YAMLError("holds a YAML alias, which lbexp never writes")
    return yaml.load(text, Loader=YAML_LOADER)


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
    text = read_text(Path(root) / MARKER).strip()
    return int(text.split()[-1]) if text else 1


def castable(have, want):
    """Whether a stored column's type reads as the schema's (a null column of an old part does)."""
    return have == want or pa.types.is_null(have) or (pa.types.is_integer(have) and pa.types.is_integer(want)) \
        or (pa.types.is_floating(want) and (pa.types.is_integer(have) or pa.types.is_floating(have)))


def type_mismatches(t, table):
    """[(column, its type, the table's type)] for each column of part `t` that the table's schema
    cannot read it as (a summary column under its current name): what verify reports, and what every
    reader refuses (check_types)."""
    from ..record.columns import canonical, summary_schema
    want = summary_schema() if table == "summary" else {"labels": LABEL_SCHEMA, "tags": TAG_SCHEMA}[table]
    out = []
    for f in t.schema:
        name = canonical(f.name) if table == "summary" else f.name
        if name in want.names and not castable(f.type, want.field(name).type):
            out.append((name, f.type, want.field(name).type))
    return out


def check_types(part, t, table):
    """A part with a column of a type the table's schema cannot read it as (a crafted or foreign part)
    is one line naming it, before the parts are put together (where pyarrow raised a traceback)."""
    for name, have, want in type_mismatches(t, table)[:1]:
        raise UserError(f"{part}: column {name} is {have}, where the {table} table holds {want}: move the part "
                        "out of the store (`lbexp verify` lists every such part)", "--store")


def config_text(cfg, digests):
    """What configs/<run_id>.yaml holds: the physics config and the digests of its input files."""
    return {**physics(cfg), "digests": dict(digests)}


def merged_from(part):
    """(the part names a merged part replaces, why its metadata was refused or None): () for an
    ordinary part, None for one unreadable or gone (its reader names it as corrupt; asked again
    next time). The metadata is a store's content, so it is trusted only as a list of part names
    of the same table (PART_NAME, never a path): anything else replaces nothing."""
    if not part.stem.endswith(MERGED):
        return (), None
    try:
        meta = pq.read_schema(part).metadata or {}
        names = json.loads(meta.get(REPLACES, b"[]"))
    except (pa.ArrowException, OSError, ValueError):
        return None, None
    if isinstance(names, list) and all(isinstance(n, str) and PART_NAME.fullmatch(n) and n != part.name
                                       for n in names):
        return tuple(names), None
    return (), f"{REPLACES.decode()} is {str(names)[:80]!r}, not a list of part names"
