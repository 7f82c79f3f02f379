"""Reports: read the store only, never recompute a simulation."""

import math
import os
from pathlib import Path

from ..errors import UserError


def fmt(v, d=2):
    """A number as report tables print it: d decimals, "n/a" for a missing or undefined one."""
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{d}f}"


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
