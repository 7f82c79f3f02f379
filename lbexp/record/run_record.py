"""What a worker returns for one run: a Record, plain data (it pickles back to the sweep's parent)."""

from dataclasses import dataclass

from ..config.resolved import require
from ..config.schema import Config
from ..status import Status


@dataclass(frozen=True)
class Record:
    """One run's outcome. `status` (lbexp.status.Status) is OK or DIVERGED (with metrics, traj,
    columns and the layer table), FAILED (with error and traceback; stored as a failure record), or
    REFUSED (an input file changed after the sweep was composed: nothing is stored)."""
    run_id: str
    cfg: Config                 # the resolved config (frozen: lbexp.config.resolved)
    digests: dict               # the input files' digests, as the run_id was computed
    provenance: dict            # record/provenance.py's fields and started_at
    status: Status = None
    error: str = None
    traceback: str = None
    metrics: dict = None
    traj: object = None         # (samples, columns) float array
    columns: tuple = None       # the trajectory's column names
    layers: object = None       # (rows, layer columns) float array, or None
    layer_columns: tuple = None

    def __post_init__(self):
        require(self.cfg, "Record")
