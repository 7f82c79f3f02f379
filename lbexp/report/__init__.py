"""Reports: read the store only, never recompute a simulation."""

import os
from pathlib import Path

from ..errors import UserError


def output_dir(out_dir):
    """The report's directory, created; an --out that cannot be written is a UserError before
    anything is computed or written."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {out}: {exc.strerror}", "--out") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise UserError(f"cannot write to {out}: permission denied", "--out")
    return out
