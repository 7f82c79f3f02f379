"""Numerical core: the paper's equations. No I/O, no hydra/typer/pandas/pyarrow/matplotlib
(numba_cache.py places numba's compile cache, as numba itself would)."""

from . import numba_cache

# before any submodule defines a cached function: numba binds a function's cache locator then
numba_cache.install()
