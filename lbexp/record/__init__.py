"""The record layer: what a run is (its run id, identity.py), where it came from (provenance.py)
and what it measured (the summary schema and its metric names, columns.py)."""
