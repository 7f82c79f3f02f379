"""Where a run's bits came from: the code, the packages that can change them, the machine.

Computed once per process, in the process that simulates (a Dask worker may be another
machine); the sweep's command line comes from the parent. Package versions are read from their
metadata, so nothing here imports Hydra, pyarrow or numba.
"""

import hashlib
import platform
import socket
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from .. import NUMERICS_VERSION, __version__

# every package whose version can move the last bits of a result, as columns (hydra-core as hydra_core)
PACKAGES = ("numpy", "numba", "llvmlite", "scipy", "pyarrow", "hydra-core", "omegaconf")
COLUMNS = ("numerics", "lbexp_version", "source_digest", "git_commit", "git_describe", "dirty", "python",
           *(p.replace("-", "_") for p in PACKAGES), "cpu", "cpu_target", "vector_bits", "blas_core", "host",
           "started_at", "command")
TYPES = {"dirty": "bool", "vector_bits": "int"}     # the rest are text
PACKAGE_DIR = Path(__file__).resolve().parent


def _version(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return ""


def source_digest():
    """sha256 over lbexp's own Python sources as installed: names the code whether or not it
    runs from a git checkout."""
    h = hashlib.sha256()
    for p in sorted(PACKAGE_DIR.rglob("*.py")):
        h.update(str(p.relative_to(PACKAGE_DIR)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:16]


def git_state(directory=PACKAGE_DIR):
    """(commit, describe, dirty) when `directory` is the lbexp/ of a git checkout (a source tree
    or an editable install); ('', '', None) for an installed copy, whose code a checkout that
    happens to surround it need not match (source_digest names that code)."""
    def git(*args):
        out = subprocess.run(["git", "-C", str(directory), *args], capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else None
    try:
        top = git("rev-parse", "--show-toplevel")
        if not top or Path(top).resolve() / "lbexp" != Path(directory).resolve():
            return "", "", None
        commit = git("rev-parse", "HEAD") or ""
        describe = git("describe", "--always", "--dirty") or ""
        return commit, describe, describe.endswith("-dirty")
    except (OSError, subprocess.SubprocessError):
        return "", "", None


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


# the functions OpenBLAS builds export that name the kernel they picked for this CPU (numpy's wheels
# bundle scipy-openblas, whose symbols carry a prefix and suffix)
CORENAME = ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename64_",
            "openblas_get_corename")


def blas_core():
    """The kernel numpy's OpenBLAS runs on this CPU (Haswell, SkylakeX, Zen, ...: OPENBLAS_CORETYPE
    overrides it), or '' where it cannot be asked. Since NUMERICS_VERSION 4 nothing a run stores
    depends on it; it is recorded so that a difference found by lbexp verify --rerun names it."""
    import ctypes
    import glob
    import os

    import numpy
    base = os.path.dirname(os.path.dirname(numpy.__file__))
    for path in sorted(glob.glob(os.path.join(base, "numpy.libs", "*openblas*"))) + ["libopenblas.so.0"]:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in CORENAME:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return (fn() or b"").decode(errors="replace").strip()
    return ""


@lru_cache(maxsize=1)
def static():
    """The columns that are the same for every run of this process."""
    commit, describe, dirty = git_state()
    from ..core.compiled import target  # numba is loaded already wherever a run is computed
    name, bits = target.cpu_target()
    out = {"numerics": str(NUMERICS_VERSION), "lbexp_version": __version__, "source_digest": source_digest(),
           "git_commit": commit, "git_describe": describe, "dirty": dirty, "python": platform.python_version(),
           "cpu": cpu_model(), "cpu_target": name, "vector_bits": bits, "blas_core": blas_core(),
           "host": socket.gethostname()}
    out.update({p.replace("-", "_"): _version(p) for p in PACKAGES})
    return out
