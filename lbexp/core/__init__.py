"""Numerical core: the paper's equations. No I/O, no hydra/typer/pandas/pyarrow/matplotlib."""
