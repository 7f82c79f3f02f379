"""How large an input file lbexp reads: runner.max_input_mb, checked before a byte is read.
No numpy here: record/identity.py hashes input files in processes that never simulate."""

import os

from ..errors import UserError
from .schema import RunnerConfig

CAP_KEY = "runner.max_input_mb"


def cap_bytes(cfg=None):
    """The largest input file lbexp reads, in bytes: runner.max_input_mb of a resolved `cfg`, or
    its default without one."""
    mb = RunnerConfig.max_input_mb if cfg is None else cfg.runner.max_input_mb
    return int(mb * 2**20)


def too_large(path, size, cap, key, what="is"):
    return UserError(f"{path} {what} {size / 2**20:.6g} MB, more than {CAP_KEY} = {cap / 2**20:g} MB "
                     f"(raise {CAP_KEY} to read it)", key)


def check_size(path, key, cap):
    """Refuse a file larger than `cap` bytes before a byte of it is read (a sparse 100 GB file
    costs nothing to make). OSError passes to the caller."""
    size = os.stat(path).st_size
    if size > cap:
        raise too_large(path, size, cap, key)
