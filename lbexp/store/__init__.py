"""The store layer: the Store (store.py) over its files (files.py: layout, atomic writes, parts;
run_files.py: each run's files; claims.py: runs in flight; tune_files.py: lbexp tune's), its joined
views (views.py) and maintenance (maintenance.py: verify, crash-safe merges); the selection `lbexp
ls` applies (select.py), SQL over the tables (sql.py) and the conversion of earlier layouts (migrate.py)."""

from .files import HOST, LABEL_SCHEMA, LAYOUT, MARKER, TAG_SCHEMA, config_text, layout, read_part
from .store import Store

__all__ = ["HOST", "LABEL_SCHEMA", "LAYOUT", "MARKER", "TAG_SCHEMA", "Store", "config_text", "layout", "read_part"]
