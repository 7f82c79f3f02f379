"""The commands on the store itself: ls, query, show, tag, verify, compact, migrate."""

from typing import Annotated, List, Optional

import typer

from .. import NUMERICS_VERSION as NUMERICS
from .app import (
    DEFAULT_STORE,
    FormatOpt,
    StoreOpt,
    check_format,
    command,
    open_store,
    parse_tags,
    print_table,
    printable,
)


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
    from ..store.select import select, shown
    check_format(fmt)
    st = open_store(store)
    print_table(shown(select(st.runs(with_failures=True), study, where or [], sort or [], limit), columns), fmt)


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
    from ..report.runs import show as shown
    for text in shown(open_store(store), run_id):
        typer.echo(printable(text))


@command(help="Tag stored runs: lbexp tag RUN_ID... KEY=VALUE... (a later value of a key replaces the earlier).")
def tag(
    items: Annotated[List[str], typer.Argument(help="Run ids (or unique prefixes), then KEY=VALUE tags.")],
    store: StoreOpt = DEFAULT_STORE,
):
    tags = parse_tags([i for i in items if "=" in i], "KEY=VALUE")
    rids = open_store(store).tag([i for i in items if "=" not in i], tags)
    typer.echo(f"tagged {len(rids)} run(s): {', '.join(f'{k}={v}' for k, v in tags)}")


@command(interrupted="the store is as it was (a rerun writes only to a scratch store, deleted)",
         help="Check the store; exit non-zero on any problem. --rerun K: compute K stored runs again here "
              "(chosen at random, or all) and compare their bits with the store's instead.")
def verify(
    store: StoreOpt = DEFAULT_STORE,
    rerun: Annotated[Optional[str], typer.Option(
        help="Re-execute K stored runs of this NUMERICS_VERSION (a positive integer, or all) on this machine, in a "
             "scratch store, and compare every column but provenance and timing, and the digests of their files, "
             "bit for bit; exit 1 on any difference.")] = None,
    rerun_seed: Annotated[Optional[int], typer.Option(
        help="Choose the runs to rerun with this seed (printed when not given), to repeat an audit.")] = None,
):
    if rerun is not None:
        return _rerun(store, rerun, rerun_seed)
    from ..store.views import other_versions
    st = open_store(store)
    problems = st.verify()
    note = other_versions(st)
    if note:
        typer.echo(note)
    for p in problems:
        typer.echo(p)
    if problems:
        typer.echo(f"{len(problems)} problem(s) in {store}", err=True)
        return 1
    typer.echo(f"ok: {len(st.finished_ids())} runs, {len(st.failures())} failed, {len(st.parts())} summary part(s) in {store}")
    return 0


def _rerun(store, text, seed):
    from ..execution.audit import audit, parse_count
    k = parse_count(text)
    st = open_store(store)
    result = audit(st, k, seed)
    side = lambda pairs: ", ".join(f"{n} {printable(str(v)) if v not in (None, '') else '(not recorded)'}"  # noqa: E731
                                   for n, v in pairs)
    typer.echo(f"rerun {len(result.runs)} of {result.considered} runs of NUMERICS_VERSION {NUMERICS} in {store} "
               f"on this machine (--rerun-seed {result.sample_seed})")
    for version, n in sorted(result.other_versions.items()):
        typer.echo(f"not rerun: {n} run(s) of NUMERICS_VERSION {version}: this lbexp computes version {NUMERICS}, "
                   "and never serves them as its results (their ids name version-" + version + " results)")
    for r in result.runs:
        if r.error:
            typer.echo(f"{r.run_id}: {printable(r.error)}")
        elif r.column is None:
            typer.echo(f"{r.run_id}: same bits")
        else:
            typer.echo(f"{r.run_id}: differs, first in {r.column}: stored {printable(repr(r.stored))}, "
                       f"here {printable(repr(r.here))}")
            typer.echo(f"  stored on: {side(r.stored_side)}")
            typer.echo(f"  here:      {side(result.here_side)}")
    bad = len(result.different)
    typer.echo(f"{len(result.runs) - bad} of {len(result.runs)} rerun run(s) gave the stored bits"
               + (f"; {bad} did not" if bad else ""), err=bool(bad))
    return 1 if bad else 0


@command(interrupted="the store is as it was, or compacted: a merge is committed by one rename (docs/store.md)",
          help="Merge small summary Parquet files; what pandas reads is unchanged.")
def compact(store: StoreOpt = DEFAULT_STORE):
    before, after = open_store(store).compact()
    typer.echo(f"{before} summary part(s) -> {after}")


@command(help="Convert a store of an earlier layout to this release's, keeping every row and file.")
def migrate(store: StoreOpt = DEFAULT_STORE):
    from ..store.migrate import migrate as convert
    for line in convert(store):
        typer.echo(line)
