"""`lbexp query`: SQL over the store, by DuckDB, reading the Parquet files where they lie.

Views: `runs` (the summary: one row per finished run), `labels` (run_id, study, variant),
`tags` (run_id, key, value, at; the latest value of each key), `failures` (run_id, error), and
`runs_labelled` (runs joined with labels: one row per run and study, as `lbexp ls` shows them).
Rows of every NUMERICS_VERSION are there: `where numerics = '3'` keeps one version's.
"""

import re

from .errors import UserError

READ = ("SELECT", "EXPLAIN")


def _parquet(store, table):
    parts = store.parts(table)
    if not parts:
        return None
    files = ", ".join("'" + str(p).replace("'", "''") + "'" for p in parts)
    return f"read_parquet([{files}], union_by_name = true)"


def connect(store):
    """A DuckDB connection with the store's views (empty ones where the store has no rows yet)."""
    import duckdb
    import pyarrow as pa

    from .columns import summary_schema
    from .store import LABEL_SCHEMA, TAG_SCHEMA
    con = duckdb.connect(":memory:")
    for name, table, schema in (("runs", "summary", summary_schema()), ("labels", "labels", LABEL_SCHEMA),
                                ("_tags_all", "tags", TAG_SCHEMA)):
        src = _parquet(store, table)
        if src is None:          # no part yet: an empty view of the right columns
            con.register(f"_{table}_empty", schema.empty_table())
            src = f"_{table}_empty"
        con.execute(f"create view {name} as select * from {src}")
    con.execute('create view tags as select run_id, key, arg_max(value, "at") as value, max("at") as "at" '
                "from _tags_all group by run_id, key")
    fails = [{"run_id": k, "error": v.get("error")} for k, v in store.failures().items()]
    con.register("_failures", pa.Table.from_pylist(fails, schema=pa.schema([("run_id", pa.string()),
                                                                             ("error", pa.string())])))
    con.execute("create view failures as select * from _failures")
    con.execute("create view runs_labelled as select distinct r.*, l.study, l.variant "
                "from runs r left join labels l using (run_id)")
    return con


def run_query(store, sql):
    """The result of `sql` as a pandas DataFrame; a query DuckDB rejects is one line naming it."""
    import duckdb
    try:
        con = connect(store)
    except duckdb.Error as exc:      # a part DuckDB cannot read: the store's fault, not the query's
        raise UserError(f"cannot read the store at {store.root} ({_first(exc)}); `lbexp verify` lists every "
                        "unreadable file", "--store") from None
    try:
        statements = con.extract_statements(sql)
        kinds = [st.type.name for st in statements]
        # a query reads: the store's files are the views' sources, and COPY ... TO or an ATTACH
        # could write over them
        if len(kinds) != 1 or kinds[0] not in READ:
            raise UserError(f"takes one statement that reads ({', '.join(k.lower() for k in READ)}), got "
                            f"{', '.join(k.lower() for k in kinds) or 'none'}", "query")
        return con.execute(sql).fetchdf()
    except duckdb.Error as exc:
        raise UserError(f"{_first(exc)} (in: {sql})", "query") from None
    finally:
        con.close()


def _first(exc):
    return re.sub(r"\s+", " ", str(exc).strip().splitlines()[0])
