"""The ResNet code's own runs on lbexp's draws, under GNU Octave (not needed by CI; about 20 minutes).

    python tests/data/resnet/code_runs.py CODE_DIR [--seeds 100]

CODE_DIR as for make_traces.py. For seeds 0 .. N-1, lbexp's resnet_res theta_hat(0) and x(0) go to
the code's DNNSim.m for the whole 10 s, architectures Res and Ful (code_runs.m); writes
reports/findings/resnet/octave_runs.csv and octave_runs.json (provenance). docs/findings.md sets
their outcomes beside lbexp's on the same draws.
"""

import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from make_traces import setup             # this folder is the script's: on sys.path when run

HERE = Path(__file__).parent
OUT = HERE.parents[2] / "reports" / "findings" / "resnet"


def main():
    a, commit, version = setup("--seeds", 100)
    from lbexp.api import compose
    from lbexp.execution.simulate import prepare
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for s in range(a.seeds):
            p = prepare(compose(["variant=resnet_res", f"seed={s}"]))
            np.savetxt(Path(tmp) / f"w{s}.txt", p.theta0, fmt="%.17g")
        np.savetxt(Path(tmp) / "x0.txt", p.x0, fmt="%.17g")
        subprocess.run(["octave-cli", "--no-gui", "-q", str(HERE / "code_runs.m"), a.code_dir, tmp, str(Path(tmp) / "x0.txt"),
                        str(OUT / "octave_runs.csv"), str(a.seeds)], check=True, cwd=tmp)
    (OUT / "octave_runs.json").write_text(json.dumps({
        "repository": "patilomkarsudhir/Lyapunov-based-ResNet-Adaptive-Control", "folder": "ResNet GitHub",
        "commit": commit, "octave": version, "seeds": a.seeds,
        "weights": "lbexp variant=resnet_res, seeds 0 .. seeds - 1", "x0": "plant resnet10's X0",
        "command": f"python tests/data/resnet/code_runs.py CODE_DIR --seeds {a.seeds}"}, indent=2) + "\n")


if __name__ == "__main__":
    main()
