import os

import pytest

# one thread per process, as in sweeps; set before numpy/numba load anywhere
for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(v, "1")

# short, well-conditioned runs for tests (docs/paper.md, "Why one run proves little")
SHORT = ["horizon=0.2", "dropout.period=0.02", "dropout.until=0.1", "gains.gamma_switch=[0.1]",
         "metrics.transient_end=0.1", "solver.dt=1e-3", "offtraj.points=50"]


@pytest.fixture
def short():
    return list(SHORT)
