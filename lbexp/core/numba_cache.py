"""Where numba caches lbexp's compiled functions, so that compiled code is never stale.

numba keys a `cache=True` function on its own source file alone. A cached function that inlines
or calls another file's function carries that function's machine code in its own cache entry:
the plant dispatchers of plants/__init__.py carry the plants', offtraj's carries them too. Edit
plants/two_link.py (or upgrade lbexp over old cache files) and numba would go on serving the old
physics to the kernel while the Python reference ran the new.

So every cached function of lbexp.core is cached under a directory named by the fingerprint of
all of lbexp.core's sources (CoreLocator), and the generated kernels carry the same fingerprint
in their text (codegen): a change in any core source gives new cache entries for all of them;
the old ones are left, never read. install() is called by lbexp/core/__init__.py before any
submodule defines a cached function; this module imports none of them.

This is the compile cache, the same kind of I/O as numba's own; the numerics never touch it.
The directory is $LBEXP_KERNEL_DIR, else $XDG_CACHE_HOME/lbexp/kernels, else ~/.cache/lbexp/kernels.
"""

import hashlib
import os
from functools import lru_cache
from pathlib import Path

from numba.core import caching

CORE = Path(__file__).resolve().parent


def kernel_dir():
    d = os.environ.get("LBEXP_KERNEL_DIR")
    if d:
        return Path(d)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "lbexp" / "kernels"


@lru_cache(maxsize=None)
def fingerprint(root=CORE):
    """sha256 over every source file of lbexp.core (its relative path and bytes)."""
    h = hashlib.sha256()
    for p in sorted(Path(root).rglob("*.py")):
        h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


# numba's locator that caches in a directory of one's choosing (named without the underscore since 0.60)
_Base = getattr(caching, "UserProvidedCacheLocator", None) or caching._UserProvidedCacheLocator


class CoreLocator(_Base):
    """numba's cache locator for lbexp.core's functions: kernel_dir()/core-<fingerprint>/..."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = str(kernel_dir() / f"core-{fingerprint()}" / self.get_suitable_cache_subpath(py_file))

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            Path(py_file).resolve().relative_to(CORE)
        except (ValueError, OSError):
            return None                     # not lbexp.core's: numba's own locators
        # the base's from_function, without its check of numba.config.CACHE_DIR
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:
            return None                     # unwritable: jitcache then refuses in one line
        return self


def install():
    """Put CoreLocator first in numba's list of cache locators (once)."""
    # numba offers no public hook for a per-package locator; (_)CacheImpl._locator_classes has held
    # the list since numba 0.4x, and tests/test_codegen.py fails if lbexp's functions stop using CoreLocator
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    classes = impl._locator_classes
    if CoreLocator not in classes:
        classes.insert(0, CoreLocator)
