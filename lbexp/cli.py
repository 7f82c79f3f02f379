"""lbexp's command line: Typer commands only; the work lives in plain modules.

User errors (lbexp.errors.UserError) become a one-line message and exit code 2 here, and only here.
"""

import math
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from .errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Reproduce, stress and extend the Lb-DDNN adaptive controller.")
report_app = typer.Typer(add_completion=False, no_args_is_help=True, help="Tables and figures from the store alone.")
app.add_typer(report_app, name="report")

StoreOpt = Annotated[Path, typer.Option("--store", help="Run store directory.")]
DEFAULT_STORE = Path("runs")
SHOWN_METRICS = ("e_rms", "ferr_rms", "u_rms", "u_paper", "e_rms_transient", "e_rms_steady", "u_max", "e_final",
                 "proj_active_share", "offtraj_rms", "theta_moved", "learn_layers", "sat_share", "rhs_evals", "wall_s")


def _groups_help():
    from .config import conf_dir
    root = Path(conf_dir())
    lines = []
    for d in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("_")):
        opts = sorted(f.stem for f in d.glob("*.yaml"))
        if opts:
            lines.append(f"{d.name}={'|'.join(opts)}")
    return "Config groups: " + "   ".join(lines) + ".   Any key: KEY=VALUE (e.g. network.width=20 solver.dt=5e-5)."


def fail(msg, code=2):
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def guard(fn):
    """Run fn(); UserError -> one line on stderr and exit 2, no traceback."""
    try:
        return fn()
    except UserError as exc:
        fail(str(exc))


@app.command(help="Run one simulation, or a sweep with --multirun. " + _groups_help())
def run(
    overrides: Annotated[Optional[List[str]], typer.Argument(help="Hydra overrides, e.g. dropout=none seed=3.")] = None,
    multirun: Annotated[bool, typer.Option("--multirun", "-m", help="Expand sweeps (a,b  range()  choice()  glob()) and run the grid.")] = False,
    store: StoreOpt = DEFAULT_STORE,
    cfg: Annotated[bool, typer.Option("--cfg", help="Print the composed config and exit.")] = False,
    study: Annotated[Optional[str], typer.Option("--study", help="Study the runs are recorded in (a label: not hashed).")] = None,
    tag: Annotated[Optional[List[str]], typer.Option("--tag", help="KEY=VALUE label for every run (repeatable).")] = None,
    note: Annotated[Optional[str], typer.Option("--note", help="Free text recorded with every run (tag note).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Rerun runs already in the store.")] = False,
    rerun_failed: Annotated[bool, typer.Option("--rerun-failed", help="Rerun runs recorded as failed.")] = False,
    fail_fast: Annotated[bool, typer.Option("--fail-fast", help="Stop the sweep at the first failed run.")] = False,
    yes: Annotated[bool, typer.Option("--yes", help="Allow a grid beyond runner.max_jobs, a run beyond runner.max_steps, "
                                                    "a sweep beyond runner.max_sweep_steps.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress line.")] = False,
    config_dir: Annotated[Optional[Path], typer.Option("--config-dir", help="Your own config directory, searched first.")] = None,
):
    import shlex
    overrides = list(overrides or [])
    cdir = str(config_dir) if config_dir else None
    # the command as lbexp understood it (recorded with each run): what was run, not how it was spelt
    flags = [f for f, on in (("--multirun", multirun), ("--force", force), ("--rerun-failed", rerun_failed),
                             ("--fail-fast", fail_fast), ("--yes", yes)) if on]
    extra = (["--study", study] if study is not None else []) + [a for t in (tag or []) for a in ("--tag", t)] + (["--note", note] if note is not None else []) \
        + (["--config-dir", cdir] if cdir else [])
    command = shlex.join(["lbexp", "run", *flags, *overrides, *extra])

    def go():
        tags = parse_tags(tag or [], "--tag") + ([("note", note)] if note is not None else [])
        if note is not None:
            from .config.validate import check_text
            check_text("--note", note)
        return _run(overrides, store, study=study, multirun=multirun, print_cfg=cfg, quiet=quiet, config_dir=cdir,
                    sweep=dict(force=force, rerun_failed=rerun_failed, fail_fast=fail_fast, yes=yes,
                               tags=tuple(tags), command=command))
    raise typer.Exit(guard(go))


@app.command(help="Tune config values with Optuna: OVERRIDES fix the configuration, SEARCH arguments "
                  "(KEY=interval(a,b), tag(log, interval(a,b)), int(interval(a,b)), choice(..), range(..), a,b) "
                  "span the space; trials are sweeps over tune.seeds tuning seeds, stored like any run. "
                  "experiment=fair_table1 tunes each controller and compares them on held-out seeds.")
def tune(
    args: Annotated[Optional[List[str]], typer.Argument(help="Overrides and KEY=DISTRIBUTION search expressions.")] = None,
    store: StoreOpt = DEFAULT_STORE,
    yes: Annotated[bool, typer.Option("--yes", help="Allow runs beyond runner.max_steps / max_sweep_steps.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No line per trial.")] = False,
    config_dir: Annotated[Optional[Path], typer.Option("--config-dir", help="Your own config directory, searched first.")] = None,
):
    import shlex
    args = list(args or [])
    cdir = str(config_dir) if config_dir else None
    command = shlex.join(["lbexp", "tune", *args])

    def go():
        _need_optuna()
        from .config.compose import compose
        from .execution import runner
        from .store import Store
        from .studies import tune as tn
        st = Store(store)
        search = dict(a.split("=", 1) for a in args if tn.is_search(a))
        overrides = [a for a in args if not tn.is_search(a)]
        cfg = compose(overrides, cdir)
        r0 = cfg["runner"]
        options = runner.Options(executor=r0["executor"], workers=r0["workers"], address=r0["address"], yes=yes,
                                 command=command, quiet=True)
        say = (lambda s: None) if quiet else (lambda s: typer.echo(s, err=True))
        runner.prestart(overrides)
        if cfg["tune"]["controllers"]:
            plan = tn.fair(st, overrides, search, cdir, options, say)
            typer.echo(f"fair comparison {plan['study']!r} stored; lbexp report fair --study {plan['study']}")
            return 0
        space, exprs = tn.space_of(cfg, search)
        tn.check(cfg, space)
        name = tn.study_name(cfg, exprs, overrides)
        say(f"study {name}: {len(space)} parameters, {cfg['tune']['trials']} trials of {cfg['tune']['seeds']} seeds")
        study = tn.tune(st, cfg, space, name, options, progress=tn._say_trial(say))
        objs = cfg["tune"]["objectives"]
        for tr in sorted(tn.pareto(study), key=lambda tr: tr.values):
            typer.echo(f"{'best' if len(objs) == 1 else 'pareto'} trial {tr.number}: {tn._fmt_params(tr.params)} -> "
                       + ", ".join(f"{m} {v:.4g}" for m, v in zip(objs, tr.values)))
        typer.echo(f"study {name} in {st.studies_db()}; its runs: lbexp ls --where tag.tune.study={name}")
        return 0
    raise typer.Exit(guard(lambda: _interruptible(go, "finished runs and trials are stored; the same command resumes")))


def _need_optuna():
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise UserError("needs optuna, which the default install leaves out: pip install 'lbexp[tune]'",
                        "lbexp tune") from None


def _interruptible(fn, kept):
    """fn(), with `kill PID` stopping it as Ctrl-C does: finished runs are committed, claims
    released and the workers' runs stopped, instead of Python's default of dying on the spot.
    An interruption says what was kept and exits 130."""
    import signal
    before = signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        return fn()
    except KeyboardInterrupt:
        typer.echo(f"interrupted: {kept}", err=True)
        return 130
    finally:
        signal.signal(signal.SIGTERM, before)


def parse_tags(items, key):
    """KEY=VALUE pairs: a key is a label (it names a column, tag.KEY), a value is free text."""
    from .config.validate import check_label, check_text
    out = []
    for item in items:
        k, eq, v = item.partition("=")
        if not eq or not k.strip() or k != k.strip():
            raise UserError(f"must be KEY=VALUE, got {item[:60].encode('unicode_escape').decode()!r}", key)
        check_label(key, k, "tag key")
        check_text(key, v)
        out.append((k, v))
    return out


def _run(*args, **kwargs):
    return _interruptible(lambda: _run_job(*args, **kwargs), "finished runs are stored; the unfinished ones are not")


def _run_job(overrides, store_dir, *, study, multirun, print_cfg, quiet, config_dir, sweep):
    """Compose, then hand the configs to runner.sweep with `sweep` (runner.Options' fields).
    `study` (--study) is a label given as text: set on the composed configs, never parsed by Hydra."""
    from .config.compose import compose
    from .config.sweep import expand
    from .config.validate import check_label
    from .execution import runner
    from .store import Store

    st = Store(store_dir)                      # a bad --store fails before anything runs
    if study is not None:
        check_label("--study", study, "study")
    if multirun:
        if not print_cfg:
            runner.prestart(overrides)         # the workers' fork server warms up meanwhile
        cfgs = [c for c, _ in expand(overrides, config_dir, force_size=sweep["yes"])]
    else:
        cfgs = [compose(overrides, config_dir)]
    if study is not None:
        cfgs = [{**c, "study": study} for c in cfgs]
    if print_cfg:
        import yaml
        for c in cfgs:
            typer.echo(yaml.safe_dump(c, sort_keys=False))
        return 0
    r0 = cfgs[0]["runner"]
    options = runner.Options(executor=r0["executor"] if multirun else "serial", workers=r0["workers"],
                             address=r0["address"], quiet=quiet or not multirun, **sweep)
    tally = runner.sweep(cfgs, st, options)
    for rid, err in tally.refused:
        typer.echo(f"error: run {rid}: {err}", err=True)
    if not multirun:
        return 2 if tally.refused else _show_single(st, tally.run_ids[0], tally)
    typer.echo(f"{tally.total} jobs: {tally.done} ok, {tally.diverged} diverged, {tally.failed} failed, "
               f"{tally.skipped} skipped (already stored), {tally.busy} run by another sweep"
               + (f", {len(tally.refused)} refused" if tally.refused else "") + f"; store {st.root}")
    for rid, err in tally.failures[:10]:
        typer.echo(f"failed {rid}: {err}", err=True)
    return 2 if tally.refused else 1 if tally.failed else 0


def _show_single(st, rid, tally):
    if tally.skipped:
        if rid in st.failures():
            typer.echo(f"run {rid}: failed earlier (lbexp show {rid}; --rerun-failed to retry)")
            return 1
        typer.echo(f"run {rid}: already in {st.root} (use --force to rerun)")
    elif tally.failed:
        typer.echo(f"run {rid}: failed: {tally.failures[0][1]}", err=True)
        return 1
    elif tally.busy:
        typer.echo(f"run {rid}: run by another lbexp process (see lbexp show {rid})")
        return 0
    _print_metrics(st, rid)
    return 0


def _print_metrics(st, rid):
    df = st.summary()
    row = df[df["run_id"] == rid].iloc[0]
    typer.echo(f"run_id  {rid}\nstatus  {row['status']}" + (f" at t = {row['diverged_at']:g} s" if row["status"] == "diverged" else ""))
    for k in SHOWN_METRICS:
        typer.echo(f"{k:16s}{row[k]:.6g}")


def _load_summary(store):
    from .store import Store
    st = Store(store)
    if not st.exists():
        raise UserError(f"no lbexp store at {store} (run `lbexp run` first)", "--store")
    return st


@app.command("ls", help="List runs in the store: one row per run and study it belongs to.")
def ls(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[Optional[str], typer.Option(help="Only this study.")] = None,
    where: Annotated[Optional[List[str]], typer.Option(
        help="A condition on any column (repeatable): KEY=VALUE, KEY!=VALUE, KEY<VALUE (<=, >, >=), KEY=a,b for any "
             "of them, KEY=null.")] = None,
    sort: Annotated[Optional[List[str]], typer.Option(help="Sort by this column (repeatable; -KEY descending).")] = None,
    limit: Annotated[Optional[int], typer.Option(help="At most this many rows.")] = None,
    fmt: Annotated[str, typer.Option("--format", help="table | csv | json")] = "table",
    columns: Annotated[Optional[str], typer.Option(help="Comma-separated columns to show.")] = None,
):
    def go():
        from .record.columns import canonical
        from .store.select import select
        _check_format(fmt)
        st = _load_summary(store)
        df = select(st.runs(with_failures=True), study, where or [], sort or [], limit)
        cols = [canonical(c) for c in columns.split(",")] if columns else \
            ["run_id", "study", "variant", "seed", "status", "e_rms", "ferr_rms", "u_paper"]
        bad = [c for c in cols if c not in df.columns]
        if bad:
            raise UserError(f"unknown column {bad[0]!r} (allowed: {', '.join(df.columns)})", "--columns")
        _print_table(df[cols], fmt)
    guard(go)


FORMATS = ("table", "csv", "json")


def _check_format(fmt):
    """Before anything is read: a bad --format is one line, not an error after the work."""
    if fmt not in FORMATS:
        raise UserError(f"unknown value {fmt!r} (allowed: {', '.join(FORMATS)})", "--format")


def _print_table(out, fmt):
    if fmt == "csv":
        typer.echo(out.to_csv(index=False), nl=False)
    elif fmt == "json":
        # every float as the shortest text that reads back to the same bits (pandas' to_json rounds)
        import json
        rows = out.astype(object).where(out.notna(), None).to_dict(orient="records")
        typer.echo(json.dumps(rows, default=lambda v: v.item() if hasattr(v, "item") else str(v)))
    else:
        typer.echo(out.to_string(index=False) if len(out) else "(no runs)")


@app.command(help="SQL over the store (DuckDB): the views runs (the summary), labels, tags, failures, and "
                  "runs_labelled (runs joined with their studies).")
def query(
    sql: Annotated[str, typer.Argument(help="A query, e.g. \"select variant, median(e_rms) from runs_labelled group by 1\".")],
    store: StoreOpt = DEFAULT_STORE,
    fmt: Annotated[str, typer.Option("--format", help="table | csv | json")] = "table",
):
    def go():
        from .store.sql import run_query
        _check_format(fmt)
        _print_table(run_query(_load_summary(store), sql), fmt)
    guard(go)


@app.command(help="Show one run: resolved config, metrics and provenance.")
def show(run_id: Annotated[str, typer.Argument(help="The run_id (a unique prefix will do).")], store: StoreOpt = DEFAULT_STORE):
    def go():
        import yaml

        from .record.columns import DIGEST_COLUMNS, METRICS, PROVENANCE
        st = _load_summary(store)
        df = st.summary()
        rid = st.resolve(run_id)
        labels = st.labels_of(rid)
        fails = st.failures()
        if rid in fails:
            body = fails[rid]
            typer.echo(f"run_id: {rid}\nstatus: failed\nerror: {body.get('error')}\n\n{body.get('traceback', '')}")
            typer.echo(yaml.safe_dump({"config": body.get("cfg"), **labels}, sort_keys=False))
            return
        row = df[df["run_id"] == rid].iloc[0]
        cfg = st.config(rid)               # read before anything is printed: a corrupt file is one line
        typer.echo(f"run_id: {rid}\nstatus: {row['status']}")
        typer.echo(yaml.safe_dump({"config": cfg, **labels}, sort_keys=False))
        typer.echo(yaml.safe_dump({"digests": {k: _py(row[k]) for k in DIGEST_COLUMNS}}, sort_keys=False))
        typer.echo(yaml.safe_dump({"metrics": {k: _py(row[k]) for k in METRICS}}, sort_keys=False))
        typer.echo(yaml.safe_dump({"provenance": {k: _py(row[k]) for k in PROVENANCE}}, sort_keys=False))
    guard(go)


@app.command(help="Label stored runs: lbexp tag RUN_ID... KEY=VALUE... (a later value of a key replaces the earlier).")
def tag(
    items: Annotated[List[str], typer.Argument(help="Run ids (or unique prefixes), then KEY=VALUE labels.")],
    store: StoreOpt = DEFAULT_STORE,
):
    def go():
        st = _load_summary(store)
        rids = [st.resolve(i) for i in items if "=" not in i]
        tags = parse_tags([i for i in items if "=" in i], "KEY=VALUE")
        if not rids or not tags:
            raise UserError("needs at least one run id and one KEY=VALUE", "tag")
        st.open_for_writing()
        with st.writing():
            st.add_tags([(r, k, v) for r in rids for k, v in tags])
        typer.echo(f"tagged {len(rids)} run(s): {', '.join(f'{k}={v}' for k, v in tags)}")
    guard(go)


@app.command(help="Convert a store of an earlier layout to this release's, keeping every row and file.")
def migrate(store: StoreOpt = DEFAULT_STORE):
    def go():
        from .store.migrate import migrate as convert
        for line in convert(store):
            typer.echo(line)
    guard(go)


def _py(v):
    if hasattr(v, "item"):
        v = v.item()
    return None if isinstance(v, float) and math.isnan(v) else v


@app.command(help="What differs between two runs: config keys, metrics, trajectories (an overlay figure).")
def diff(
    a: Annotated[str, typer.Argument(help="A run_id (a unique prefix will do).")],
    b: Annotated[str, typer.Argument(help="Another run_id.")],
    store: StoreOpt = DEFAULT_STORE,
    out: Annotated[Path, typer.Option(help="Directory for the figure and its CSV.")] = Path("reports/diff"),
    tol: Annotated[float, typer.Option(help="Relative tolerance for where the trajectories first differ.")] = 1e-9,
):
    def go():
        from .report.runs import diff as run_diff
        if not tol >= 0:
            raise UserError(f"must be >= 0, got {tol}", "--tol")
        _echo_report(store, run_diff, a, b, out, tol)
    guard(go)


@app.command(help="The trajectories of one or more runs, overlaid: ||e||, ||f - Phi_hat||, ||u||, ||theta_hat||.")
def plot(
    run_ids: Annotated[List[str], typer.Argument(help="Run ids (unique prefixes will do).")],
    store: StoreOpt = DEFAULT_STORE,
    out: Annotated[Path, typer.Option(help="Directory for the figure and its CSV.")] = Path("reports/plot"),
):
    def go():
        from .report.runs import plot as run_plot
        _echo_report(store, run_plot, run_ids, out)
    guard(go)


@app.command(help="One study against another, paired by seed (and --pair-by keys): per metric the median "
                  "improvement of the second over the first, bootstrap 95 % CI, Wilcoxon p, Holm-corrected p.")
def compare(
    study: Annotated[List[str], typer.Option(help="The two studies, A then B (give --study twice).")],
    pair_by: Annotated[Optional[List[str]], typer.Option(help="Config keys runs are matched by, besides the seed.")] = None,
    where: Annotated[Optional[List[str]], typer.Option(help="A condition both sides' runs must meet (as in ls).")] = None,
    where_a: Annotated[Optional[List[str]], typer.Option(help="A condition on A's runs only.")] = None,
    where_b: Annotated[Optional[List[str]], typer.Option(help="A condition on B's runs only.")] = None,
    metric: Annotated[Optional[List[str]], typer.Option(help="Metrics (repeatable; default e_rms ferr_rms u_paper "
                                                             "offtraj_rms).")] = None,
    store: StoreOpt = DEFAULT_STORE,
    fmt: Annotated[str, typer.Option("--format", help="table | csv | json")] = "table",
):
    def go():
        import pandas as pd

        from .report.compare import METRICS
        from .report.compare import compare as run_compare
        _check_format(fmt)
        rows = run_compare(_load_summary(store), study, pair_by or [], where or [], metric or METRICS, where_a or [],
                           where_b or [])
        df = pd.DataFrame(rows)[["a", "b", "metric", "n", "median", "lo", "hi", "p", "p_holm", "share"]]
        if fmt == "table":
            typer.echo(f"improvement of {study[1]!r} over {study[0]!r}, paired by seed"
                       + (f" and {', '.join(pair_by)}" if pair_by else "") + ": 100 (A - B) / A per pair")
            df = df.drop(columns=["a", "b"]).round({"median": 1, "lo": 1, "hi": 1, "share": 2})
            for c in ("p", "p_holm"):
                df[c] = df[c].map(lambda v: "n/a" if v != v else f"{v:.2g}")
            df = df.rename(columns={"median": "median %", "lo": "CI lo", "hi": "CI hi", "p_holm": "p (Holm)",
                                    "share": "improves"})
        _print_table(df, fmt)
    guard(go)


@app.command(help="Check the store; exit non-zero on any problem.")
def verify(store: StoreOpt = DEFAULT_STORE):
    def go():
        st = _load_summary(store)
        problems = st.verify()
        for p in problems:
            typer.echo(p)
        if problems:
            typer.echo(f"{len(problems)} problem(s) in {store}", err=True)
            return 1
        typer.echo(f"ok: {len(st.finished_ids())} runs, {len(st.failures())} failed, {len(st.parts())} summary part(s) in {store}")
        return 0
    raise typer.Exit(guard(go))


@app.command(help="Merge small summary Parquet files; what pandas reads is unchanged.")
def compact(store: StoreOpt = DEFAULT_STORE):
    def go():
        st = _load_summary(store)
        before, after = st.compact()
        typer.echo(f"{before} summary part(s) -> {after}")
    guard(go)


@app.command(help="Step-size study: rerun a configuration over seeds at dt, dt/2, dt/4; compare distributions.")
def converge(
    overrides: Annotated[Optional[List[str]], typer.Argument(help="Hydra overrides of the base configuration.")] = None,
    seeds: Annotated[int, typer.Option(help="Seeds per step size.")] = 10,
    store: StoreOpt = DEFAULT_STORE,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
):
    def go():
        from .studies.convergence import study
        typer.echo(study(list(overrides or []), seeds, store, quiet))
    guard(go)


def _echo_report(store, write, *args):
    """A report writer on the store, each line it returns (what it wrote) on stdout."""
    for line in write(_load_summary(store), *args):
        typer.echo(line)


@report_app.command("paper", help="Table I and Figures 2-4 over seeds, from the store.")
def report_paper(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study holding the paper_table1 runs.")] = "paper_table1",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/paper"),
):
    def go():
        from .report.paper import write_paper_report
        _echo_report(store, write_paper_report, study, out)
    guard(go)


@report_app.command("ladder", help="The attribution ladder (experiment=authors_ladder): the authors' code to lbexp's "
                                    "defaults, one change per rung.")
def report_ladder(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study holding the authors_ladder runs.")] = "authors_ladder",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/ladder"),
    select: Annotated[Optional[int], typer.Option(help="Also the improvement a best-of-N-seeds protocol reports.")] = None,
):
    def go():
        from .report.ladder import write_ladder_report
        _echo_report(store, write_ladder_report, study, out, select)
    guard(go)


@report_app.command("fair", help="The fair comparison (lbexp tune experiment=fair_table1): paper vs tuned gains.")
def report_fair(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study of the comparison.")] = "fair_table1",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/fair"),
):
    def go():
        _need_optuna()
        from .report.fair import write_fair_report
        _echo_report(store, write_fair_report, study, out)
    guard(go)


@report_app.command("grid", help="A metric against one or two swept keys (lines, or --heatmap), from the store.")
def report_grid(
    study: Annotated[str, typer.Option(help="Study to plot.")],
    x: Annotated[str, typer.Option("--x", help="Swept config key (dotted) for the x axis.")],
    metric: Annotated[str, typer.Option(help="Metric column, e.g. e_rms.")],
    y: Annotated[Optional[str], typer.Option("--y", help="Second swept key: one line per value.")] = None,
    heatmap: Annotated[bool, typer.Option("--heatmap", help="A heatmap over --x and --y instead of lines.")] = False,
    where: Annotated[Optional[List[str]], typer.Option(help="KEY=VALUE: keep only these runs (repeatable).")] = None,
    store: StoreOpt = DEFAULT_STORE,
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/grid"),
):
    def go():
        from .report.grid import write_grid_report
        _echo_report(store, write_grid_report, study, x, y, metric, heatmap, out, where or [])
    guard(go)


def main():
    """The console script: a usage error (a missing argument, an unknown option or command) is one
    line and exit 2, as every other user error is, not click's boxed panel."""
    import sys

    # the click that typer is built on (typer vendors its own): its usage errors' base class
    usage_error = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
    try:
        code = app(standalone_mode=False)
    except usage_error as exc:
        if exc.format_message():             # (a group called bare has printed its help already)
            where = exc.ctx.command_path if getattr(exc, "ctx", None) is not None else "lbexp"
            typer.echo(f"error: {exc.format_message()} (see: {where} --help)", err=True)
        sys.exit(2)
    except typer.Abort:                      # Ctrl-C outside a run
        code = 130
    if code == 130:
        _handled_keyboard_interrupt()
    sys.exit(code if isinstance(code, int) else 0)


def _handled_keyboard_interrupt():
    """Tell CPython the Ctrl-C was handled. A KeyboardInterrupt that passes through exec() of a
    string (scipy's array_api_compat runs `exec("from numpy import *")` when a run first imports
    it) sets the interpreter's _Py_UnhandledKeyboardInterrupt even though lbexp catches it later,
    and `python -m lbexp` then ends by SIGINT instead of exit 130. Where the flag cannot be
    reached (no shared libpython symbol), nothing changes."""
    try:
        import ctypes
        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
    except (ImportError, ValueError, AttributeError, OSError):
        pass
