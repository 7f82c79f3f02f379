"""Reports: read the store only, never recompute a simulation."""
