"""A report written whole or not at all.

A report is written into a temporary directory beside its output directory and moved in, file by
file (each an atomic rename), only once every file is written. An interrupt (Ctrl-C, `kill`) or an
error while it is written leaves the output directory as it was and removes the temporary one, so a
directory never holds half of one report and half of the one before. Files of the output directory
that the report does not write are left alone.
"""

import contextlib
import os
import shutil
import uuid

from . import output_dir


@contextlib.contextmanager
def staged(out):
    """Yield the directory to write the report in; on a normal exit its files replace out's."""
    existed = os.path.lexists(out)
    out = output_dir(out)         # an --out that cannot be written: one line, before anything is computed
    tmp = out.parent / f".tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}-{out.name}"
    tmp.mkdir()
    try:
        yield tmp
        for p in sorted(tmp.rglob("*")):
            dest = out / p.relative_to(tmp)
            if p.is_dir():
                dest.mkdir(exist_ok=True)
            else:
                os.replace(p, dest)
    except BaseException:
        if not existed:           # made for this report, still empty: a report that failed leaves nothing
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def written(write, out):
    """write(directory) -> the lines it reports, run staged: the lines name out, not the temporary."""
    with staged(out) as tmp:
        lines = list(write(tmp))
    return [line.replace(str(tmp), str(out)) for line in lines]
