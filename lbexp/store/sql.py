"""`lbexp query`: SQL over the store, by DuckDB, on the store's tables read into memory.

Views: `runs` (the summary: one row per finished run), `labels` (run_id, study, variant),
`tags` (run_id, key, value, at; the latest value of each key), `failures` (run_id, error), and
`runs_labelled` (runs joined with labels: one row per run and study, as `lbexp ls` shows them).
Rows of every NUMERICS_VERSION are there: `where numerics = '3'` keeps one version's.
"""

import re

from ..errors import UserError

READ = ("SELECT", "EXPLAIN")


def _table(store, table, schema):
    """One of the store's tables as an Arrow table, read by lbexp's own reader (a corrupt part is a
    UserError naming it; parts written before a column was added or renamed line up as in `ls`)."""
    import pyarrow as pa

    from ..record.columns import canonical
    tables = [t for _, t in store.read_parts(table)]
    tables = [t.rename_columns([canonical(c) for c in t.column_names]) for t in tables]
    if not tables:
        return schema.empty_table()
    return pa.concat_tables(tables, promote_options="default")


def connect(store):
    """A DuckDB connection with the store's views (empty ones where the store has no rows yet).

    The store's tables are read into memory first and registered, then the connection loses all
    access to files, extensions and the network (enable_external_access = false, with the
    configuration locked): whatever a query says, EXPLAIN ANALYZE COPY ... TO or read_csv included,
    it can only read those tables, never write or read a file."""
    import duckdb
    import pyarrow as pa

    from ..record.columns import summary_schema
    from .files import LABEL_SCHEMA, TAG_SCHEMA
    con = duckdb.connect(":memory:")
    for name, table, schema in (("runs", "summary", summary_schema()), ("labels", "labels", LABEL_SCHEMA),
                                ("_tags_all", "tags", TAG_SCHEMA)):
        con.register(f"_{name}_src", _table(store, table, schema))
        con.execute(f"create view {name} as select * from _{name}_src")
    con.execute('create view tags as select run_id, key, arg_max(value, "at") as value, max("at") as "at" '
                "from _tags_all group by run_id, key")
    fails = [{"run_id": k, "error": v.get("error")} for k, v in store.failures().items()]
    con.register("_failures", pa.Table.from_pylist(fails, schema=pa.schema([("run_id", pa.string()),
                                                                             ("error", pa.string())])))
    con.execute("create view failures as select * from _failures")
    con.execute("create view runs_labelled as select distinct r.*, l.study, l.variant "
                "from runs r left join labels l using (run_id)")
    con.execute("set enable_external_access = false")
    con.execute("set lock_configuration = true")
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
        raise UserError(f"{_first(exc)} (in: {_shown(sql)})", "query") from None
    finally:
        con.close()


SHOWN = 200     # characters of a failed query echoed in its error line


def _shown(sql):
    """The query as an error line quotes it: on one line, at most SHOWN characters."""
    one = " ".join(sql.split())
    return one if len(one) <= SHOWN else f"{one[:SHOWN]}... ({len(sql)} characters)"


def _first(exc):
    """DuckDB's message, first line, cut (it can quote an identifier of the query whole)."""
    return _shown(re.sub(r"\s+", " ", str(exc).strip().splitlines()[0]))
