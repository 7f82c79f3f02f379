"""`lbexp compare --study A --study B`: one study's runs against another's, paired.

Runs are matched by seed and by the `--pair-by` keys; finished and diverged runs alike are pairs
(report/outcomes.py). Each metric gets the paired improvement of B over A by the reports' one
paired procedure (report/signed_rank.py: the Hodges-Lehmann shift of log(A / B) per pair as a
percent, the interval that inverts its signed-rank test, the test's p), the probability of
improvement, McNemar's test of the divergences, Holm's adjustment within the families --family
declares (default: the whole table), and the survivors-only figures beside, by the same code as
`report paper` (report/stats.paired_table). A pairing that leaves a run without a
partner, or gives a run two, is refused, naming the keys that tell the runs apart. `lbexp power`
plans seeds from the same pairs (report/power.py).
"""



from ..errors import UserError
from ..record.columns import config_columns, shown_in
from ..store.select import select
from . import stale_note
from .levels import ALPHA
from .outcomes import runs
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


def check_metrics(metrics):
    from ..record.columns import METRICS as ALL
    for m in metrics:
        if m not in ALL:
            raise UserError(f"unknown metric {m!r} (allowed: {', '.join(ALL)})", "--metric")
    # a metric named twice would be tested twice, and double its weight in Holm's correction
    return list(dict.fromkeys(metrics))


MCNEMAR = "divergence"       # how --family names the comparison's McNemar test


def families(groups, metrics):
    """(metric or None for McNemar) -> family name, from --family groups ("e_rms,ferr_rms" each): a
    group's tests are one family, named by its members; the tests no group names are one more family,
    "rest". No groups: one family of every test."""
    allowed = list(metrics) + [MCNEMAR]
    of = {}
    for g in groups:
        names = [x.strip() for x in g.split(",") if x.strip()]
        if not names:
            raise UserError(f"{g!r} names no test (allowed: {', '.join(allowed)})", "--family")
        for x in names:
            if x not in allowed:
                raise UserError(f"{x!r} is no test of this comparison (allowed: {', '.join(allowed)}; a metric "
                                "must also be given to --metric)", "--family")
            if x in of:
                raise UserError(f"{x!r} is in two families ({of[x]!r} and {','.join(names)!r}): a test belongs "
                                "to one", "--family")
            of[x] = ",".join(names)
    return {m: of.get(m, "rest" if groups else "all") for m in list(metrics)} | \
        {None: of.get(MCNEMAR, "rest" if groups else "all")}


def compare(store, studies, pair_by=(), where=(), metrics=METRICS, where_a=(), where_b=(), family=()):
    """(rows of paired_table: B (studies[1]) against A (studies[0]), notes of rows left out). `where`
    selects both sides' runs, `where_a` and `where_b` one side's (e.g. two variants of one study);
    `family` the --family groups (`families`)."""
    metrics = check_metrics(metrics)
    of = families(family, metrics)
    a, b, notes = sides(store, studies, pair_by, where, where_a, where_b)
    for m in metrics:
        for side, name in ((a, studies[0]), (b, studies[1])):
            if (side[m] < 0).any():
                raise UserError(f"{m} is negative in runs of study {name!r}: the paired log ratio needs a metric "
                                "of one sign; choose another", "--metric")
    names = side_names(studies, where_a, where_b)
    rows = paired_table([({"a": names[0], "b": names[1]}, a, b)], list(metrics), family=lambda _, m: of[m])
    return rows, notes


# compare's table: its columns, and the table format's names and rounding
COLUMNS = ["a", "b", "metric", "family", "family_size", "n", "failures", "effect", "lo", "hi", "p", "p_holm", "share",
           "poi", "mcnemar_p", "mcnemar_family", "mcnemar_holm", "surv_n", "surv_effect", "surv_p_holm"]
SHOWN = {"effect": "effect %", "lo": "CI lo", "hi": "CI hi", "p_holm": "p (Holm)", "share": "improves",
         "failures": "failed", "poi": "P(improve)", "mcnemar_holm": "McNemar (Holm)", "surv_n": "surv n",
         "surv_effect": "surv effect %", "surv_p_holm": "surv p (Holm)"}


def table(rows, pair_by=(), fmt="table"):
    """(the header line, or None, and the DataFrame) `lbexp compare` prints for compare()'s rows:
    every column for csv and json, the reader's names and rounding for a table."""
    import pandas as pd
    df = pd.DataFrame(rows)[COLUMNS]
    if fmt != "table":
        return None, df
    a, b = rows[0]["a"], rows[0]["b"]
    header = (f"improvement of {b!r} over {a!r}, paired by seed" + (f" and {', '.join(pair_by)}" if pair_by else "")
              + f": per pair log(A / B), every seed counted ({rows[0]['n']} pairs, {rows[0]['failures']} with a "
              "failure: +inf where only A diverged, -inf where only B did, 0 where both did); effect: its "
              "Hodges-Lehmann shift as a percent, CI: the interval that inverts the signed-rank test (it excludes 0 "
              f"exactly where p < {ALPHA:g}); Holm within each family; survivors: the pairs where both finished")
    df = df.drop(columns=["a", "b", "mcnemar_p", "mcnemar_family", "family_size"])
    df = df.round({"effect": 1, "lo": 1, "hi": 1, "share": 2, "poi": 2, "surv_effect": 1})
    for c in ("p", "p_holm", "mcnemar_holm", "surv_p_holm"):
        df[c] = df[c].map(lambda v: "n/a" if v != v else f"{v:.2g}")
    return header, df.rename(columns=SHOWN)
