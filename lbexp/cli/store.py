"""The commands on the store itself: ls, query, show, tag, verify, compact, migrate."""

from typing import Annotated, List, Optional

import typer

from ..errors import UserError
from .app import DEFAULT_STORE, FormatOpt, StoreOpt, check_format, command, open_store, parse_tags, plain, print_table


@command(name="ls", help="List runs in the store: one row per run and study it belongs to.")
def ls(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[Optional[str], typer.Option(help="Only this study.")] = None,
    where: Annotated[Optional[List[str]], typer.Option(
        help="A condition on any column (repeatable): KEY=VALUE, KEY!=VALUE, KEY<VALUE (<=, >, >=), KEY=a,b for any "
             "of them, KEY=null.")] = None,
    sort: Annotated[Optional[List[str]], typer.Option(help="Sort by this column (repeatable; -KEY descending).")] = None,
    limit: Annotated[Optional[int], typer.Option(help="At most this many rows.")] = None,
    fmt: FormatOpt = "table",
    columns: Annotated[Optional[str], typer.Option(help="Comma-separated columns to show.")] = None,
):
    from ..record.columns import canonical, shown_in
    from ..store.select import select
    check_format(fmt)
    st = open_store(store)
    df = select(st.runs(with_failures=True), study, where or [], sort or [], limit)
    cols = [canonical(c) for c in columns.split(",")] if columns else \
        ["run_id", "study", "variant", "seed", "status", *shown_in("paper")]
    bad = [c for c in cols if c not in df.columns]
    if bad:
        raise UserError(f"unknown column {bad[0]!r} (allowed: {', '.join(df.columns)})", "--columns")
    print_table(df[cols], fmt)


@command(help="SQL over the store (DuckDB): the views runs (the summary), labels, tags, failures, and "
              "runs_labelled (runs joined with their studies).")
def query(
    sql: Annotated[str, typer.Argument(help="A query, e.g. \"select variant, median(e_rms) from runs_labelled group by 1\".")],
    store: StoreOpt = DEFAULT_STORE,
    fmt: FormatOpt = "table",
):
    from ..store.sql import run_query
    check_format(fmt)
    print_table(run_query(open_store(store), sql), fmt)


@command(help="Show one run: resolved config, metrics and provenance.")
def show(run_id: Annotated[str, typer.Argument(help="The run_id (a unique prefix will do).")], store: StoreOpt = DEFAULT_STORE):
    import yaml

    from ..record.columns import DIGEST_COLUMNS, METRICS, PROVENANCE
    st = open_store(store)
    df = st.summary()
    rid = st.resolve(run_id)
    labels = st.labels_of(rid)
    fails = st.failures()
    if rid in fails:
        body = fails[rid]
        typer.echo(f"run_id: {rid}\nstatus: failed\nerror: {body.get('error')}\n\n{body.get('traceback', '')}")
        typer.echo(yaml.safe_dump({"config": body.get("cfg"), **labels}, sort_keys=False))
        return 0
    row = df[df["run_id"] == rid].iloc[0]
    cfg = st.config(rid)               # read before anything is printed: a corrupt file is one line
    typer.echo(f"run_id: {rid}\nstatus: {row['status']}")
    typer.echo(yaml.safe_dump({"config": cfg, **labels}, sort_keys=False))
    for title, keys in (("digests", DIGEST_COLUMNS), ("metrics", METRICS), ("provenance", PROVENANCE)):
        typer.echo(yaml.safe_dump({title: {k: plain(row[k]) for k in keys}}, sort_keys=False))


@command(help="Tag stored runs: lbexp tag RUN_ID... KEY=VALUE... (a later value of a key replaces the earlier).")
def tag(
    items: Annotated[List[str], typer.Argument(help="Run ids (or unique prefixes), then KEY=VALUE tags.")],
    store: StoreOpt = DEFAULT_STORE,
):
    st = open_store(store)
    rids = [st.resolve(i) for i in items if "=" not in i]
    tags = parse_tags([i for i in items if "=" in i], "KEY=VALUE")
    if not rids or not tags:
        raise UserError("needs at least one run id and one KEY=VALUE", "tag")
    st.open_for_writing()
    with st.writing():
        st.add_tags([(r, k, v) for r in rids for k, v in tags])
    typer.echo(f"tagged {len(rids)} run(s): {', '.join(f'{k}={v}' for k, v in tags)}")


@command(help="Check the store; exit non-zero on any problem.")
def verify(store: StoreOpt = DEFAULT_STORE):
    st = open_store(store)
    problems = st.verify()
    for p in problems:
        typer.echo(p)
    if problems:
        typer.echo(f"{len(problems)} problem(s) in {store}", err=True)
        return 1
    typer.echo(f"ok: {len(st.finished_ids())} runs, {len(st.failures())} failed, {len(st.parts())} summary part(s) in {store}")
    return 0


@command(help="Merge small summary Parquet files; what pandas reads is unchanged.")
def compact(store: StoreOpt = DEFAULT_STORE):
    before, after = open_store(store).compact()
    typer.echo(f"{before} summary part(s) -> {after}")


@command(help="Convert a store of an earlier layout to this release's, keeping every row and file.")
def migrate(store: StoreOpt = DEFAULT_STORE):
    from ..store.migrate import migrate as convert
    for line in convert(store):
        typer.echo(line)
