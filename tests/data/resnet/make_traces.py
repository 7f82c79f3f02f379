"""Reference traces from the ResNet code (MATLAB), run under GNU Octave (not needed by CI).

    python tests/data/resnet/make_traces.py CODE_DIR [--steps 100]

CODE_DIR: the folder "ResNet GitHub" of a checkout of
patilomkarsudhir/Lyapunov-based-ResNet-Adaptive-Control (GPL-3.0: it stays outside this
repository; only what it outputs is here). Writes traces.npz here: the weights and x(0) of lbexp's
variant=resnet_res seed 0, and for the code's architectures Res, Ful (lbexp's chain) and Mono the
states, controls, f - Phi per step and the final theta_hat that its DNNSim.m computes from them
(trace.m); and the same from those weights times 0.1 (prefix small_), a run that stays far from
divergence, so that rounding is not amplified (the seed-0 Res run heads for divergence). provenance.json records the code's commit and the Octave version.
tests/test_resnet_code.py compares lbexp against these.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
ARCHS = ("Res", "Ful", "Mono")


def setup(flag, default):
    """(the arguments: CODE_DIR and `flag`, the code's commit, Octave's version), lbexp importable:
    what this script and code_runs.py both start with."""
    ap = argparse.ArgumentParser()
    ap.add_argument("code_dir")
    ap.add_argument(flag, type=int, default=default)
    a = ap.parse_args()
    sys.path.insert(0, str(HERE.parents[2]))
    commit = subprocess.run(["git", "-C", a.code_dir, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    version = subprocess.run(["octave-cli", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    return a, commit, version


def main():
    a, commit, version = setup("--steps", 100)
    from lbexp.api import compose
    from lbexp.execution.simulate import prepare
    p = prepare(compose(["variant=resnet_res", "seed=0", "horizon=1"]))
    with tempfile.TemporaryDirectory() as tmp:
        w, x = Path(tmp) / "weights.txt", Path(tmp) / "x0.txt"
        np.savetxt(w, p.theta0, fmt="%.17g")
        np.savetxt(x, p.x0, fmt="%.17g")
        ws = Path(tmp) / "small_weights.txt"
        np.savetxt(ws, 0.1 * p.theta0, fmt="%.17g")
        for tag, wf in (("", w), ("small_", ws)):
            subprocess.run(["octave-cli", "--no-gui", "-q", str(HERE / "trace.m"), a.code_dir, str(wf), str(x), tmp,
                            str(a.steps), tag], check=True, cwd=tmp)
        out = {"theta0": p.theta0, "x0": p.x0}
        for tag in ("", "small_"):
            for arch in ARCHS:
                for name in ("x", "u", "ftilde", "theta_final"):
                    out[f"{tag}{arch}_{name}"] = np.loadtxt(Path(tmp) / f"{tag}{arch}_{name}.txt", delimiter=",", ndmin=1)
    np.savez_compressed(HERE / "traces.npz", **out)
    (HERE / "provenance.json").write_text(json.dumps({
        "repository": "patilomkarsudhir/Lyapunov-based-ResNet-Adaptive-Control", "folder": "ResNet GitHub",
        "commit": commit, "octave": version, "steps": a.steps,
        "weights": "lbexp variant=resnet_res seed 0: network.init=uniform on [-0.5, 0.5) from the seed's stream; "
                   "small_: those times 0.1",
        "x0": "plant resnet10's X0 (MATLAB's default stream: -1 + 2 rand(10, 1) at start-up)",
        "command": "python tests/data/resnet/make_traces.py CODE_DIR --steps 100"}, indent=2) + "\n")


if __name__ == "__main__":
    main()
