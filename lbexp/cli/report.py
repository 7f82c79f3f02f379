"""The commands that read the store and write tables and figures: report *, diff, plot, compare,
and converge (a study of step sizes, which runs and then compares)."""

from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..errors import UserError
from .app import (
    DEFAULT_STORE,
    FormatOpt,
    StoreOpt,
    check_format,
    command,
    echo_lines,
    need_optuna,
    open_store,
    print_table,
    report_app,
)


@command(help="What differs between two runs: config keys, metrics, trajectories (an overlay figure).")
def diff(
    a: Annotated[str, typer.Argument(help="A run_id (a unique prefix will do).")],
    b: Annotated[str, typer.Argument(help="Another run_id.")],
    store: StoreOpt = DEFAULT_STORE,
    out: Annotated[Path, typer.Option(help="Directory for the figure and its CSV.")] = Path("reports/diff"),
    tol: Annotated[float, typer.Option(help="Relative tolerance for where the trajectories first differ.")] = 1e-9,
):
    from ..report.runs import diff as run_diff
    if not tol >= 0:
        raise UserError(f"must be >= 0, got {tol}", "--tol")
    echo_lines(run_diff(open_store(store), a, b, out, tol))


@command(help="The trajectories of one or more runs, overlaid: ||e||, ||f - Phi_hat||, ||u||, ||theta_hat||.")
def plot(
    run_ids: Annotated[List[str], typer.Argument(help="Run ids (unique prefixes will do).")],
    store: StoreOpt = DEFAULT_STORE,
    out: Annotated[Path, typer.Option(help="Directory for the figure and its CSV.")] = Path("reports/plot"),
):
    from ..report.runs import plot as run_plot
    echo_lines(run_plot(open_store(store), run_ids, out))


@command(help="One study against another, paired by seed (and --pair-by keys): per metric the median "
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
    fmt: FormatOpt = "table",
):
    import pandas as pd

    from ..report.compare import METRICS
    from ..report.compare import compare as run_compare
    check_format(fmt)
    rows, notes = run_compare(open_store(store), study, pair_by or [], where or [], metric or METRICS, where_a or [],
                              where_b or [])
    for note in notes:
        typer.echo(note, err=True)
    df = pd.DataFrame(rows)[["a", "b", "metric", "n", "median", "lo", "hi", "p", "p_holm", "share"]]
    if fmt == "table":
        typer.echo(f"improvement of {study[1]!r} over {study[0]!r}, paired by seed"
                   + (f" and {', '.join(pair_by)}" if pair_by else "") + ": 100 (A - B) / A per pair")
        df = df.drop(columns=["a", "b"]).round({"median": 1, "lo": 1, "hi": 1, "share": 2})
        for c in ("p", "p_holm"):
            df[c] = df[c].map(lambda v: "n/a" if v != v else f"{v:.2g}")
        df = df.rename(columns={"median": "median %", "lo": "CI lo", "hi": "CI hi", "p_holm": "p (Holm)",
                                "share": "improves"})
    print_table(df, fmt)


@command(help="Step-size study: rerun a configuration over seeds at dt, dt/2, dt/4; compare distributions.")
def converge(
    overrides: Annotated[Optional[List[str]], typer.Argument(help="Hydra overrides of the base configuration.")] = None,
    seeds: Annotated[int, typer.Option(help="Seeds per step size.")] = 10,
    store: StoreOpt = DEFAULT_STORE,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
    yes: Annotated[bool, typer.Option("--yes", help="Allow runs beyond runner.max_steps / max_sweep_steps.")] = False,
):
    import shlex

    from ..studies.convergence import study
    overrides = list(overrides or [])
    command = shlex.join(["lbexp", "converge", *overrides, f"--seeds={seeds}", *(["--yes"] if yes else [])])
    typer.echo(study(overrides, seeds, store, quiet, command=command, yes=yes))


@command(report_app, "paper", help="Table I and Figures 2-4 over seeds, from the store.")
def report_paper(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study holding the paper_table1 runs.")] = "paper_table1",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/paper"),
):
    from ..report.paper import write_paper_report
    echo_lines(write_paper_report(open_store(store), study, out))


@command(report_app, "ladder", help="The attribution ladder (experiment=authors_ladder): the authors' code to lbexp's "
                                    "defaults, one change per rung.")
def report_ladder(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study holding the authors_ladder runs.")] = "authors_ladder",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/ladder"),
    select: Annotated[Optional[int], typer.Option(help="Also the improvement a best-of-N-seeds protocol reports.")] = None,
):
    from ..report.ladder import write_ladder_report
    echo_lines(write_ladder_report(open_store(store), study, out, select))


@command(report_app, "fair", help="The fair comparison (lbexp tune experiment=fair_table1): paper vs tuned gains.")
def report_fair(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study of the comparison.")] = "fair_table1",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/fair"),
):
    need_optuna()
    from ..report.fair import write_fair_report
    echo_lines(write_fair_report(open_store(store), study, out))


@command(report_app, "grid", help="A metric against one or two swept keys (lines, or --heatmap), from the store.")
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
    from ..report.grid import write_grid_report
    echo_lines(write_grid_report(open_store(store), study, x, y, metric, heatmap, out, where or []))
