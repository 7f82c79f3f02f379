"""The numerical core imports no I/O, config or plotting library."""

import subprocess
import sys


def test_core_imports_nothing_heavy():
    code = ("import sys, lbexp.core.kernel, lbexp.core.closed_loop, lbexp.core.metrics, lbexp.core.generalisation;"
            "bad = [m for m in ('hydra', 'omegaconf', 'typer', 'pandas', 'pyarrow', 'matplotlib') if m in sys.modules];"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
