"""The Python API for notebooks: compose a config, run it, get metrics and trajectories. No store."""

from .config.compose import compose, with_seed  # noqa: F401
from .config.resolved import replace  # noqa: F401
from .execution.simulate import Result, simulate  # noqa: F401
from .record.identity import run_id  # noqa: F401

__all__ = ["compose", "with_seed", "replace", "simulate", "run_id", "Result"]
