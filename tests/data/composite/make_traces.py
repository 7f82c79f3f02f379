"""Reference traces from the composite Lb-DNN code (MATLAB, MIT), run under GNU Octave (not needed by CI).

    python tests/data/composite/make_traces.py CODE_DIR [--steps 100]

CODE_DIR: a checkout of patilomkarsudhir/Composite-Adaptive-Lyapunov-Based-Deep-Neural-Network (its
code stays outside this repository; only what it outputs is here). For the code's 10 x 10 network and
a 5 x 5 one, from lbexp's theta_hat(0) and test set of experiment=composite_authors seed 0 (passed to
the code in its layout: each layer's vec(V) column-major), trace.m runs DNNSim.m's Traditional and
Composite laws for --steps steps and records e, f - Phi, u per step, norm(Gamma) after each step's
update, the test-set error per step and the final theta_hat. Writes traces.npz and provenance.json
here; tests/test_composite.py compares lbexp against them.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
SIZES = ((5, 5), (10, 10))
LAWS = ("Traditional", "Composite")
FIELDS = ("e", "ferr", "u", "theta", "test", "gnorm")


def config(depth, width, steps):
    from lbexp.api import compose
    return compose(["experiment=composite_authors", "variant=comp_composite", "seed=0", f"horizon={steps * 0.01}",
                    f"network.depth={depth}", f"network.width={width}"])


def code_layout(theta, sizes):
    """lbexp's theta (each V_j of shape (L_j + 1, L_{j+1}) row-major) in the code's (vec(V_j), column-major)."""
    from lbexp.core import composite
    off = composite.offsets(sizes)
    return np.concatenate([theta[off[j]:off[j + 1]].reshape(sizes[j] + 1, sizes[j + 1]).T.ravel()
                           for j in range(len(sizes) - 1)])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("code_dir")
    ap.add_argument("--steps", type=int, default=100)
    a = ap.parse_args()
    sys.path.insert(0, str(HERE.parents[2]))
    from lbexp.core import problem
    from lbexp.execution.simulate import prepare
    commit = subprocess.run(["git", "-C", a.code_dir, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    version = subprocess.run(["octave-cli", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    out = {}
    for depth, width in SIZES:
        cfg = config(depth, width, a.steps)
        p = prepare(cfg)
        sizes = tuple(int(s) for s in p.sizes)
        X = problem.testset_points(cfg, p.plant.n)
        key = f"{depth}x{width}"
        out[f"{key}_theta0"], out[f"{key}_xrand"] = p.theta0, X
        with tempfile.TemporaryDirectory() as tmp:
            np.savetxt(Path(tmp) / "theta0.txt", code_layout(p.theta0, sizes), fmt="%.17g")
            np.savetxt(Path(tmp) / "xrand.txt", X, fmt="%.17g")
            subprocess.run(["octave-cli", "--no-gui", "-q", str(HERE / "trace.m"), a.code_dir, tmp, str(depth),
                            str(width), str(a.steps)], check=True, cwd=tmp)
            for law in LAWS:
                for name in FIELDS:
                    out[f"{key}_{law}_{name}"] = np.loadtxt(Path(tmp) / f"{law}_{name}.txt", delimiter=",", ndmin=1)
    np.savez_compressed(HERE / "traces.npz", **out)
    (HERE / "provenance.json").write_text(json.dumps({
        "repository": "patilomkarsudhir/Composite-Adaptive-Lyapunov-Based-Deep-Neural-Network",
        "folder": "Two Link", "licence": "MIT", "commit": commit, "octave": version, "steps": a.steps,
        "sizes": [f"{d} x {w}" for d, w in SIZES],
        "inputs": "lbexp experiment=composite_authors seed 0: theta_hat(0) = U[-0.5, 0.5) from the seed's stream "
                  "(in the code's layout), the test set testset.points = 100 from its own stream",
        "instrumentation": "one line after DNNSim.m's Gamma update: global GN; GN(end+1)=norm(Gamma);",
        "command": "python tests/data/composite/make_traces.py CODE_DIR --steps 100"}, indent=2) + "\n")


if __name__ == "__main__":
    main()
