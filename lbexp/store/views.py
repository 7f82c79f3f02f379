"""The store's tables joined as reports read them: runs with their studies and tags, the rows of
the running NUMERICS_VERSION, one run's labels."""

import pyarrow as pa

from .. import NUMERICS_VERSION
from ..errors import UserError
from ..status import Status
from .files import LABEL_SCHEMA, PART_KINDS, TAG_SCHEMA, unreadable


def runs(store, with_failures=False):
    """The summary joined with the labels: one row per (run, study membership), with the
    columns study and variant, and a column tag.KEY per tag key. A run in no study (made
    through the API) appears once, with study and variant null. with_failures adds the failed
    runs (status 'failed', their config columns and error)."""
    import pandas as pd
    df = store.summary()
    if with_failures:
        fails = store.failures()
        if fails:   # failed runs have no summary row; their configs still give every config column
            from ..record.columns import flatten_stored
            fdf = pd.DataFrame([{"run_id": k, "status": Status.FAILED, **flatten_stored(v.get("cfg") or {}),
                                 "error": v.get("error")} for k, v in fails.items()])
            df = pd.concat([df, fdf], ignore_index=True)
    df = df.merge(store.labels(), on="run_id", how="left")
    tags = store.tags()
    if len(tags):
        wide = tags.pivot(index="run_id", columns="key", values="value")
        wide.columns = [f"tag.{k}" for k in wide.columns]
        df = df.merge(wide, left_on="run_id", right_index=True, how="left")
    return df


def current(store):
    """(runs() rows of this NUMERICS_VERSION, number of rows of earlier versions left out).

    An upgrade that changes the numerics changes every run_id, so a sweep run again beside old
    results stores each configuration twice; reports must not pool the two.
    """
    df = store.runs()
    keep = df["numerics"] == str(NUMERICS_VERSION)
    return canonical(df[keep]), int((~keep).sum())


def older_counts(numerics):
    """{version: runs} of the versions other than this NUMERICS_VERSION in a summary's numerics column."""
    counts = numerics.astype(str).value_counts() if len(numerics) else {}
    return {v: int(n) for v, n in dict(counts).items() if v != str(NUMERICS_VERSION)}


def other_versions(store):
    """One line for the user on the store's runs of other NUMERICS_VERSIONs, or None: they keep their
    ids (the version enters every run id), so no run of this version is ever served from them."""
    if not store.exists():
        return None
    try:
        df = store.summary(columns=["numerics"])
    except UserError:       # an unreadable part: verify names it, and this note waits for a readable store
        return None
    old = older_counts(df["numerics"])
    if not old:
        return None
    counts = ", ".join(f"{n} of NUMERICS_VERSION {v}" for v, n in sorted(old.items()))
    return (f"{counts}: kept under their run ids, never served as NUMERICS_VERSION {NUMERICS_VERSION} results "
            f"(`lbexp run` computes such configs anew; reports read version {NUMERICS_VERSION} only; ls and query "
            "list every version's rows, with their numerics)")


# A report's bootstrap resamples rows by position and its sums run in row order, and the store holds
# rows in the order the runs finished, which the workers' timing sets: in that order two stores of
# the same runs would give intervals that differ in the third digit.
ORDER = ("study", "variant", "seed", "run_id")


def canonical(df):
    """The rows of `df` in one order that the runs alone decide (ORDER), whatever order they were stored in."""
    return df.sort_values(list(ORDER), kind="stable", na_position="last", ignore_index=True)


def labels_of(store, rid):
    """{'studies': [{'study', 'variant'}, ...], 'tags': {key: value}} of one run."""
    lab = store.labels()
    lab = lab[lab["run_id"] == rid]
    tags = store.tags()
    tags = tags[tags["run_id"] == rid]
    return {"studies": [{"study": s, "variant": v} for s, v in zip(lab["study"], lab["variant"])],
            "tags": dict(zip(tags["key"], tags["value"]))}


def read_table(store, table, schema):
    """A labels or tags table as a DataFrame (empty with its columns where it has no parts)."""
    import pandas as pd
    parts = store.read_parts(table)
    if not parts:
        return pd.DataFrame({f.name: pd.Series(dtype=object) for f in schema})
    tables = []
    for p, t in parts:
        if t.schema.names != schema.names:
            raise unreadable(p, ValueError(f"columns {t.schema.names}, not {schema.names}"), PART_KINDS[table])
        tables.append(t.cast(schema))
    return pa.concat_tables(tables).to_pandas()


def labels(store):
    """Every membership (run_id, study, variant), once each."""
    return read_table(store, "labels", LABEL_SCHEMA).drop_duplicates(ignore_index=True)


def tags(store):
    """(run_id, key, value, at): the latest value of each key of each run."""
    t = read_table(store, "tags", TAG_SCHEMA).sort_values("at", kind="stable")
    return t.drop_duplicates(["run_id", "key"], keep="last", ignore_index=True)
