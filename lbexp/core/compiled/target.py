"""What numba compiles lbexp's kernels for on this host: the CPU and its widest vector (the batched
loop's lane count, solver.batch=auto), and the LLVM setting the generated code needs.

Compilation runs with LLVM's SLP (straight-line) vectoriser switched on for lbexp's kernel
alone (slp_vectorize), restoring numba's setting afterwards. numba leaves it off by default since
LLVM miscompilations were reported in 2023 (numba PR #8852); the generated code needs it to put
the per-column locals into vector registers. tests/test_codegen.py checks the generated pass
against the reference bit for bit for five shape classes and every activation, and
tests/test_kernel.py and tests/test_plants.py whole runs for every plant and solver.
"""

import contextlib

from numba.core import config


def cpu_target():
    """(LLVM CPU name, widest vector in bits) that numba compiles the kernel for on this host."""
    import llvmlite.binding as llvm
    name = config.CPU_NAME or llvm.get_host_cpu_name()
    feats = config.CPU_FEATURES
    if feats is None:
        on = {k for k, v in llvm.get_host_cpu_features().items() if v}
    else:
        on = {f[1:] for f in feats.split(",") if f.startswith("+")}
    bits = 512 if "avx512f" in on else 256 if "avx" in on else 128
    return name, bits


def host_lanes():
    """Doubles in the widest vector numba compiles for here: solver.batch=auto's lane count."""
    return cpu_target()[1] // 64


@contextlib.contextmanager
def slp_vectorize():
    old = config.SLP_VECTORIZE
    config.SLP_VECTORIZE = 1
    try:
        yield
    finally:
        config.SLP_VECTORIZE = old
