"""The store layer: the run store's files and tables (store.py), the selection `lbexp ls` applies
(select.py), SQL over the tables (sql.py) and the conversion of earlier layouts (migrate.py)."""

from .files import HOST, LABEL_SCHEMA, LAYOUT, MARKER, TAG_SCHEMA, config_text, layout, read_part
from .store import Store

__all__ = ["HOST", "LABEL_SCHEMA", "LAYOUT", "MARKER", "TAG_SCHEMA", "Store", "config_text", "layout", "read_part"]
