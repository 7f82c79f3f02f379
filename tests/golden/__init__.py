"""Golden values: a few short pinned runs, their metrics as float.hex, per NUMERICS_VERSION.

A change that moves any bit of these fails tests/test_golden.py until NUMERICS_VERSION is
bumped (lbexp/__init__.py) and the new values recorded with

    python -m tests.golden            (--extend: add metrics added since, moving nothing recorded)

which writes tests/golden/numerics_<N>.json for the current version (never over an existing
file: values once recorded for a version are that version's definition).
"""

import hashlib
import json
import sys
from pathlib import Path

from lbexp.record.columns import MEASUREMENTS

SHORT = ["horizon=0.2", "dropout.period=0.02", "dropout.until=0.1", "gains.gamma_switch=[0.1]",
         "metrics.transient_end=0.1", "solver.dt=1e-3", "offtraj.points=50"]
CASES = {
    "paper_rk4_masks": SHORT,
    "paper_euler": SHORT + ["solver=euler"],
    "dnn_no_dropout": ["horizon=0.2", "metrics.transient_end=0.1", "solver.dt=1e-3", "offtraj.points=50", "variant=dnn"],
    "projection_acting": SHORT + ["projection.margin=1.05"],
    "user_plant": SHORT + ["plant.name=custom", "plant.target=tests.user_plants:pendulum", "network.depth=2",
                           "network.width=4", "dropout.keep=2"],
    # the default configuration (the paper's Dropout DNN: dt 1e-4, 10 s, the switches at 2 s) and its DNN row
    "default_seed0": ["seed=0"],
    "default_dnn_seed0": ["seed=0", "variant=dnn"],
}
# the cases short enough for the numpy reference backend (the defaults take 100 000 steps)
SHORT_CASES = [k for k in CASES if not k.startswith("default_")]
SKIP = MEASUREMENTS          # not numbers the numerics define
# The trajectory's hash is taken at every millisecond, the default of every version recorded before the
# default moved to the paper's 0.01 s (docs/store.md): what a case pins is the numerics, not what a
# store keeps, and tests/test_record.py shows the coarser grid is every tenth row of this one
RECORD = ["record.interval=1e-3"]
DIR = Path(__file__).parent


def path(version):
    return DIR / f"numerics_{version}.json"


def load(version):
    """The recorded cases of `version`, metrics under their current names (lbexp.columns.ALIASES)."""
    from lbexp.record.columns import canonical
    cases = json.loads(path(version).read_text())
    for case in cases.values():
        case["values"] = {canonical(k): v for k, v in case["values"].items()}
    return cases


def compute(overrides):
    """{metric: float.hex or int}, plus the sha256 of the trajectory's bytes, for one case."""
    import numpy as np

    from lbexp.api import compose, simulate
    res = simulate(compose(overrides + RECORD))
    out = {}
    for k, v in sorted(res.metrics.items()):
        if k in SKIP or k == "status":
            continue
        out[k] = float(v).hex() if isinstance(v, float) else int(v)
    out["status"] = res.metrics["status"]
    out["traj_sha256"] = hashlib.sha256(np.ascontiguousarray(res.traj).tobytes()).hexdigest()
    return out


def extend():
    """Add to this version's file the metrics added since it was recorded (a new column is no change of
    numerics); refuses if any recorded value moved, which needs a NUMERICS_VERSION bump instead."""
    from lbexp import NUMERICS_VERSION
    p = path(NUMERICS_VERSION)
    cases = json.loads(p.read_text())
    for name, case in cases.items():
        got = compute(case["overrides"])
        moved = {k: v for k, v in case["values"].items() if got.get(k) != v}
        if moved:
            sys.exit(f"{name}: recorded values moved ({sorted(moved)}): bump NUMERICS_VERSION and record anew")
        case["values"].update({k: v for k, v in got.items() if k not in case["values"]})
    p.write_text(json.dumps(cases, indent=1, sort_keys=True) + "\n")
    print(f"extended {p}")


def record():
    from lbexp import NUMERICS_VERSION
    p = path(NUMERICS_VERSION)
    if p.exists():
        sys.exit(f"{p} exists: the golden values of NUMERICS_VERSION {NUMERICS_VERSION} are recorded already; "
                 "bump NUMERICS_VERSION if the numerics changed")
    values = {name: {"overrides": ov, "values": compute(ov)} for name, ov in CASES.items()}
    p.write_text(json.dumps(values, indent=1, sort_keys=True) + "\n")
    print(f"wrote {p}")
