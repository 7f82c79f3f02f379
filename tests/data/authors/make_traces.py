"""Reference traces from the authors' MATLAB code, run under GNU Octave (not needed by CI).

    python tests/data/authors/make_traces.py CODE_DIR [--steps 100]

CODE_DIR: a checkout of saia-akbari/Lyapunov-based-dropout-deep-neural-network-adaptive-controller
at branch Lb-Dropout-DNN-vs.-Lb-DNN. Writes traces.npz here: the weights lbexp draws for
network.init=authors seed 0 (MATLAB's default stream), and for each arm the states, controls,
f - Phi, ||theta_hat|| per step and the final theta_hat that DNN_func.m and RDNN_func.m compute
from them, plus the masks RDNN_func drew (trace.m). provenance.json records the code's commit
and the Octave version. tests/test_authors.py compares lbexp against these.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("code_dir")
    ap.add_argument("--steps", type=int, default=100)
    a = ap.parse_args()
    sys.path.insert(0, str(HERE.parents[2]))
    from lbexp.core.problem import draw_theta0
    theta0 = draw_theta0(None, 2500, "authors", 1.0, seed=0)
    commit = subprocess.run(["git", "-C", a.code_dir, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    version = subprocess.run(["octave-cli", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    with tempfile.TemporaryDirectory() as tmp:
        w = Path(tmp) / "weights.txt"
        np.savetxt(w, theta0, fmt="%.17g")
        # unsaturated weights and a mask for the Jacobian check (trace.m's last part)
        rng = np.random.default_rng(22)
        small = rng.normal(0.0, 0.3, 2500)
        small_masks = np.zeros((25, 10))
        for j in range(25):
            small_masks[j, rng.choice(10, 3, replace=False)] = 1.0
        np.savetxt(Path(tmp) / "small_weights.txt", small, fmt="%.17g")
        np.savetxt(Path(tmp) / "small_masks.txt", small_masks, fmt="%d")
        subprocess.run(["octave-cli", "--no-gui", "-q", str(HERE / "trace.m"), a.code_dir, str(w), tmp, str(a.steps)],
                       check=True, cwd=tmp)
        out = {"theta0": theta0}
        for arm in ("dnn", "rdnn"):
            for name in ("x", "u", "ftilde", "theta_norm", "theta_final"):
                out[f"{arm}_{name}"] = np.loadtxt(Path(tmp) / f"{arm}_{name}.txt", delimiter=",", ndmin=1)
        out["small_theta"], out["small_masks"], out["small_eta"] = small, small_masks, np.array([0.3, -0.2, 0.5, 0.1, -0.4])
        for arm in ("dnn", "rdnn"):
            out[f"small_{arm}_lambdas"] = np.loadtxt(Path(tmp) / f"small_{arm}_lambdas.txt", delimiter=",")
            out[f"small_{arm}_phi"] = np.loadtxt(Path(tmp) / f"small_{arm}_phi.txt", delimiter=",")
        out["rdnn_masks"] = np.loadtxt(Path(tmp) / "rdnn_masks.txt", delimiter=",").reshape(a.steps, 25, 10)
    np.savez_compressed(HERE / "traces.npz", **out)
    (HERE / "provenance.json").write_text(json.dumps({
        "repository": "saia-akbari/Lyapunov-based-dropout-deep-neural-network-adaptive-controller",
        "branch": "Lb-Dropout-DNN-vs.-Lb-DNN", "commit": commit, "octave": version, "steps": a.steps,
        "weights": "lbexp network.init=authors, seed 0 (numpy RandomState(5489), 10 * random_sample(2500))",
        "masks": "Octave's rand('state', 1), replayed by trace.m",
        "command": "python tests/data/authors/make_traces.py CODE_DIR --steps %d" % a.steps}, indent=2) + "\n")


if __name__ == "__main__":
    main()
