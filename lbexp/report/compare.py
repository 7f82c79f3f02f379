"""`lbexp compare --study A --study B`: one study's runs against another's, paired.

Runs are matched by seed and by the `--pair-by` keys; finished and diverged runs alike are pairs
(report/outcomes.py). Each metric gets the paired improvement of B over A (100 (A - B) / A per
pair: median, bootstrap 95 % CI, Wilcoxon p, the probability of improvement, McNemar's test of
the divergences, Holm's adjustment across the table, and the survivors-only figures beside), by
the same code as `report paper` (report/stats.paired_table). A pairing that leaves a run without a
partner, or gives a run two, is refused, naming the keys that tell the runs apart. `lbexp power`
plans seeds from the same pairs (report/power.py).
"""

import math

import numpy as np

from ..errors import UserError
from ..record.columns import config_columns, shown_in
from ..store.select import select
from . import stale_note
from .outcomes import median, paired, runs
from .power import seeds_needed, smallest_effect
from .stats import paired_table

METRICS = shown_in("compare")              # the default --metric
KEYS = [k for k, _ in config_columns()]


def _differing(df, keys):
    return [k for k in KEYS if k not in keys and df[k].nunique(dropna=False) > 1]


def _side(current, study, where, pair_by):
    df = runs(select(current, study, where))
    if df.empty:
        raise UserError(f"study {study!r} has no runs" + (f" matching {' '.join(where)}" if where else ""),
                        "--study")
    keys = ["seed", *pair_by]
    dup = df[df.duplicated(keys, keep=False)]
    if len(dup):
        first = dup.iloc[0][keys].to_dict()
        same = dup[(dup[keys] == list(first.values())).all(axis=1)]
        raise UserError(f"study {study!r} has {len(same)} runs for {first}: they differ in "
                        f"{', '.join(_differing(same, keys)) or 'their variant label'}; add the key to --pair-by or "
                        "narrow the runs with --where", "--pair-by")
    return df.set_index(keys)


def sides(store, studies, pair_by=(), where=(), where_a=(), where_b=()):
    """(A, B, notes): the two sides' runs (finished and diverged), indexed by seed and the --pair-by
    keys, every run with exactly one partner."""
    if len(studies) != 2:
        raise UserError(f"needs exactly two, got {len(studies)}", "--study")
    for k in pair_by:
        if k not in KEYS:
            raise UserError(f"unknown key {k!r} (allowed: {', '.join(KEYS)})", "--pair-by")
    if studies[0] == studies[1] and list(where_a) == list(where_b):
        raise UserError(f"compares study {studies[0]!r} with itself: every pair is a run against itself; give two "
                        "studies, or --where-a and --where-b to pick two sets of its runs", "--study")
    current, stale = store.current()
    a, b = (_side(current, s, list(where) + list(w), list(pair_by)) for s, w in zip(studies, (where_a, where_b)))
    only_a, only_b = sorted(set(a.index) - set(b.index)), sorted(set(b.index) - set(a.index))
    if only_a or only_b:
        side, extra = (studies[0], only_a) if only_a else (studies[1], only_b)
        ra, rb = a.reset_index(), b.reset_index()
        keys = [k for k in ["seed", *KEYS] if set(ra[k].astype(str)) != set(rb[k].astype(str))]
        raise UserError(f"{len(extra)} runs of study {side!r} have no partner (matched by seed and --pair-by "
                        f"{list(pair_by) or 'nothing'}: {extra[:3]}{' ...' if len(extra) > 3 else ''}); the two sides' "
                        f"values differ in {', '.join(dict.fromkeys(keys))}", "--pair-by")
    return a, b, stale_note(stale)


def side_names(studies, where_a=(), where_b=()):
    """How a headline names the two sides: the study, and its --where-a / --where-b conditions."""
    return tuple(s + (f" [{' '.join(w)}]" if w else "") for s, w in zip(studies, (where_a, where_b)))


def _check_metrics(metrics):
    from ..record.columns import METRICS as ALL
    for m in metrics:
        if m not in ALL:
            raise UserError(f"unknown metric {m!r} (allowed: {', '.join(ALL)})", "--metric")
    # a metric named twice would be tested twice, and double its weight in Holm's correction
    return list(dict.fromkeys(metrics))


def compare(store, studies, pair_by=(), where=(), metrics=METRICS, where_a=(), where_b=()):
    """(rows of paired_table: B (studies[1]) against A (studies[0]), notes of rows left out). `where`
    selects both sides' runs, `where_a` and `where_b` one side's (e.g. two variants of one study)."""
    metrics = _check_metrics(metrics)
    a, b, notes = sides(store, studies, pair_by, where, where_a, where_b)
    names = side_names(studies, where_a, where_b)
    rows = paired_table([({"a": names[0], "b": names[1]}, a, b)], list(metrics))
    return rows, notes


def plan(store, studies, metric, effect, power=0.8, alpha=0.05, where=(), where_a=(), where_b=(), pair_by=()):
    """`lbexp power`: (the seeds needed to detect `effect` % with `power` at `alpha`, the smallest effect
    the study's own N detects, N, failures, the observed median, notes)."""
    metric = _check_metrics([metric])[0]
    if not (math.isfinite(effect) and effect != 0 and -1000 <= effect <= 100):
        raise UserError(f"must be a non-zero percent improvement in [-1000, 100], got {effect:g}", "--effect")
    if not 0 < power < 1:
        raise UserError(f"must be in (0, 1), got {power:g}", "--power")
    if not 0 < alpha < 1:
        raise UserError(f"must be in (0, 1), got {alpha:g}", "--alpha")
    a, b, notes = sides(store, studies, pair_by, where, where_a, where_b)
    pct, fixed = paired(a, b, metric)
    if np.isnan(pct).any():
        raise UserError(f"{metric} is undefined (NaN) in some pairs; choose another", "--metric")
    need = seeds_needed(pct, fixed, effect, alpha, power)
    least = smallest_effect(pct, fixed, len(pct), alpha, power)
    return {"needed": need, "smallest": least, "n": len(pct), "failures": int(fixed.sum()),
            "median": median(pct), "names": side_names(studies, where_a, where_b)}, notes
