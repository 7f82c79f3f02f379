"""`lbexp compare --study A --study B`: one study's runs against another's, paired.

Runs are matched by seed and by the `--pair-by` keys; each metric gets the paired improvement of
B over A (100 (A - B) / A per pair: median, bootstrap 95 % CI, Wilcoxon p, Holm's adjustment
across the table, share of pairs that improve), by the same code as `report paper`
(report/stats.paired_table). A pairing that leaves a run without a partner, or gives a run two,
is refused, naming the keys that tell the runs apart.
"""

from ..errors import UserError
from ..record.columns import config_columns, shown_in
from ..store.select import select
from . import stale_note
from .stats import paired_table

METRICS = shown_in("compare")              # the default --metric
KEYS = [k for k, _ in config_columns()]


def _differing(df, keys):
    return [k for k in KEYS if k not in keys and df[k].nunique(dropna=False) > 1]


def _side(current, study, where, pair_by):
    df = select(current, study, where)
    df = df[df["status"] == "ok"]
    if df.empty:
        raise UserError(f"study {study!r} has no finished runs" + (f" matching {' '.join(where)}" if where else ""),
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


def compare(store, studies, pair_by=(), where=(), metrics=METRICS, where_a=(), where_b=()):
    """(rows of paired_table: B (studies[1]) against A (studies[0]), notes of rows left out). `where`
    selects both sides' runs, `where_a` and `where_b` one side's (e.g. two variants of one study)."""
    if len(studies) != 2:
        raise UserError(f"needs exactly two, got {len(studies)}", "--study")
    for k in pair_by:
        if k not in KEYS:
            raise UserError(f"unknown key {k!r} (allowed: {', '.join(KEYS)})", "--pair-by")
    from ..record.columns import METRICS as ALL
    for m in metrics:
        if m not in ALL:
            raise UserError(f"unknown metric {m!r} (allowed: {', '.join(ALL)})", "--metric")
    # a metric named twice would be tested twice, and double its weight in Holm's correction
    metrics = list(dict.fromkeys(metrics))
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
    rows = paired_table([({"a": studies[0], "b": studies[1]}, a, b)], list(metrics))
    return rows, stale_note(stale)
