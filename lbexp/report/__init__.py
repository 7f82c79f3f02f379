"""Reports: read the store only, never recompute a simulation."""

import math
import os
import re
from pathlib import Path

from ..errors import UserError


def fmt(v, d=2):
    """A number as report tables print it: d decimals, "n/a" for a missing or undefined one."""
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{d}f}"


def fmt_pct(v, d=1):
    """A per-seed percent improvement or a statistic of them: -inf (only the second arm diverged) stays
    -inf, everything else as fmt."""
    return "-inf" if v == -math.inf else fmt(v, d)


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


STEM_MAX = 120


def file_stem(*parts):
    """A file name (no directory) made of labels and conditions: characters other than letters,
    digits and ._=+,- become '_', runs of dots collapse, so that no label or --where value a report
    is named after can leave --out; a long stem is cut and given a digest of the whole."""
    import hashlib
    text = "_".join(str(p) for p in parts)
    stem = re.sub(r"\.{2,}", ".", re.sub(r"[^A-Za-z0-9._=+,-]", "_", text)).lstrip(".") or "_"
    if len(stem) > STEM_MAX:
        stem = stem[:STEM_MAX - 9] + "-" + hashlib.sha256(text.encode()).hexdigest()[:8]
    return stem


def stale_note(n):
    """What a report says when store.current() left out `n` rows (nothing when none were)."""
    return [f"left out {n} stored runs of an earlier numerics version; re-run the sweep to recompute them"] if n else []
