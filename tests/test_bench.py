"""The benchmarks run (issue 45, item 3, in part): sections at a tiny size (LBEXP_BENCH_TINY=1), so that a
section that crashes is a failing test. `rhs` and `batch` rotted unseen (a frozen Problem's field set,
the batched pass's old signature) because no test ran them."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("rhs", "weights", "batch")


def test_the_in_process_sections_run_and_print_their_figures():
    env = {**os.environ, "LBEXP_BENCH_TINY": "1"}
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench.py"), *SECTIONS], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    for s in SECTIONS:
        assert f"## {s}:" in r.stdout, (s, r.stdout[-2000:])
    assert r.stdout.count("(same bits: True)") == 3, r.stdout          # every batched lane its single-seed run
    assert "ratio" in r.stdout and " us" in r.stdout
