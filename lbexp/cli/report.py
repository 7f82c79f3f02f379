"""The commands that read the store and write tables and figures: report *, diff, plot, compare, power."""

from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..errors import UserError
from ..report import levels
from ..report.staging import written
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

# what an interrupted report keeps (report/staging.py)
KEPT = "the output directory is as it was"


@command(interrupted=KEPT, help="What differs between two runs: config keys, metrics, trajectories (an overlay figure).")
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
    st = open_store(store)
    echo_lines(written(lambda d: run_diff(st, a, b, d, tol), out))


@command(interrupted=KEPT, help="The trajectories of one or more runs, overlaid: ||e||, ||f - Phi_hat||, ||u||, ||theta_hat||.")
def plot(
    run_ids: Annotated[List[str], typer.Argument(help="Run ids (unique prefixes will do).")],
    store: StoreOpt = DEFAULT_STORE,
    out: Annotated[Path, typer.Option(help="Directory for the figure and its CSV.")] = Path("reports/plot"),
):
    from ..report.runs import plot as run_plot
    st = open_store(store)
    echo_lines(written(lambda d: run_plot(st, run_ids, d), out))


@command(help="One study against another, paired by seed (and --pair-by keys): per metric the improvement of "
              "the second over the first (Hodges-Lehmann shift of the log ratios, as a percent), the 95 % interval "
              "that inverts its Wilcoxon signed-rank test, p, and Holm-corrected p within each --family.")
def compare(
    study: Annotated[List[str], typer.Option(help="The two studies, A then B (give --study twice).")],
    pair_by: Annotated[Optional[List[str]], typer.Option(help="Config keys runs are matched by, besides the seed.")] = None,
    where: Annotated[Optional[List[str]], typer.Option(help="A condition both sides' runs must meet (as in ls).")] = None,
    where_a: Annotated[Optional[List[str]], typer.Option(help="A condition on A's runs only.")] = None,
    where_b: Annotated[Optional[List[str]], typer.Option(help="A condition on B's runs only.")] = None,
    metric: Annotated[Optional[List[str]], typer.Option(help="Metrics (repeatable; default e_rms ferr_rms u_paper "
                                                             "offtraj_rms).")] = None,
    family: Annotated[Optional[List[str]], typer.Option(
        help="Tests that form one Holm family, comma-separated: metrics, and 'divergence' for McNemar's test "
             "(repeatable; the tests no --family names are one more; default: every test one family).")] = None,
    store: StoreOpt = DEFAULT_STORE,
    fmt: FormatOpt = "table",
):
    from ..report.compare import METRICS, table
    from ..report.compare import compare as run_compare
    check_format(fmt)
    rows, notes = run_compare(open_store(store), study, pair_by or [], where or [], metric or METRICS, where_a or [],
                              where_b or [], family or [])
    for note in notes:
        typer.echo(note, err=True)
    header, df = table(rows, pair_by or [], fmt)
    if header:
        typer.echo(header)
    print_table(df, fmt)


@command(help="Seeds planned: how many seeds a paired comparison needs to detect an effect, from a study's own pairs.")
def power(
    study: Annotated[List[str], typer.Option(help="The study (once: both sides from it), or A then B.")],
    metric: Annotated[str, typer.Option(help="The metric compared.")] = "e_rms",
    effect: Annotated[float, typer.Option(help="The improvement to detect, percent of A (100 (A - B) / A).")] = 10.0,
    power_: Annotated[float, typer.Option("--power", help="The power wanted.")] = levels.POWER,
    alpha: Annotated[float, typer.Option(help="The level of the test's family (two-sided signed-rank, as the "
                                              "reports test).")] = levels.ALPHA,
    family_size: Annotated[int, typer.Option(help="Tests in the family: one test meets alpha / m, Holm's first "
                                                  "step.")] = 1,
    where: Annotated[Optional[List[str]], typer.Option(help="A condition both sides' runs must meet.")] = None,
    where_a: Annotated[Optional[List[str]], typer.Option(help="A condition on A's runs only.")] = None,
    where_b: Annotated[Optional[List[str]], typer.Option(help="A condition on B's runs only.")] = None,
    pair_by: Annotated[Optional[List[str]], typer.Option(help="Config keys runs are matched by, besides the seed.")] = None,
    store: StoreOpt = DEFAULT_STORE,
):
    from ..report.power import lines, plan
    studies = list(study) * 2 if len(study) == 1 else list(study)
    out, notes = plan(open_store(store), studies, metric, effect, power_, alpha, where or [], where_a or [],
                      where_b or [], pair_by or [], family_size)
    for note in notes:
        typer.echo(note, err=True)
    echo_lines(lines(out, metric, effect, power_, alpha, family_size))


# The study reports that read a store's study and write a directory, and nothing more: (command,
# report module and its writer, the study by default, the command's help, the --study help)
STUDY_REPORTS = [
    ("paper", "paper", "write_paper_report", "paper_table1", "Table I and Figures 2-4 over seeds, from the store.",
     "Study holding the paper_table1 runs."),
    ("resnet", "resnet", "write_resnet_report", "resnet_main", "The Lb-ResNet's claim over the fully connected "
     "network (experiment=resnet_main), paired by seed and under the code's best-of-N selection.",
     "Study holding the resnet_main runs."),
    ("factorial", "factorial", "write_factorial_report", "authors_factorial", "The 2^5 factorial over the authors' "
     "choices (experiment=authors_factorial): main effects and interactions.", "Study holding the authors_factorial runs."),
    ("fair", "fair", "write_fair_report", "fair_table1", "The fair comparison (lbexp tune experiment=fair_table1): "
     "paper vs tuned gains.", "Study of the comparison."),
]


def _study_report(name, module, writer, default, help_, study_help):
    """Register `lbexp report NAME`: report.MODULE.WRITER(store, study, out), staged (written)."""
    def report(
        store: StoreOpt = DEFAULT_STORE,
        study: Annotated[str, typer.Option(help=study_help)] = default,
        out: Annotated[Path, typer.Option(help="Output directory.")] = Path(f"reports/{name}"),
    ):
        if name == "fair":
            need_optuna()
        import importlib
        write = getattr(importlib.import_module(f"lbexp.report.{module}"), writer)
        st = open_store(store)
        echo_lines(written(lambda d: write(st, study, d), out))
    report.__name__ = f"report_{name}"
    command(report_app, name, interrupted=KEPT, help=help_)(report)


for _entry in STUDY_REPORTS:
    _study_report(*_entry)


@command(report_app, "ladder", interrupted=KEPT, help="The attribution ladder (experiment=authors_ladder): the authors' code to lbexp's "
                                    "defaults, one change per rung.")
def report_ladder(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study holding the authors_ladder runs.")] = "authors_ladder",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/ladder"),
    select: Annotated[Optional[int], typer.Option(help="Also the improvement a best-of-N-seeds protocol reports.")] = None,
    factorial: Annotated[str, typer.Option(help="Study of the factorial whose contexts each rung's sentence cites "
                                                "(left out where the store has none).")] = "authors_factorial",
):
    from ..report.ladder import write_ladder_report
    st = open_store(store)
    echo_lines(written(lambda d: write_ladder_report(st, study, d, select, factorial), out))


@command(report_app, "composite", interrupted=KEPT, help="The composite Lb-DNN's Table I over seeds (experiment=composite_main), "
                                       "its claims paired by seed beside the paper's single run.")
def report_composite(
    store: StoreOpt = DEFAULT_STORE,
    study: Annotated[str, typer.Option(help="Study holding the composite_main (or composite_authors) runs.")] = "composite_main",
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("reports/composite"),
    arch_study: Annotated[Optional[str], typer.Option(help="Also Table II over seeds from this study "
                                                           "(experiment=composite_arch).")] = None,
):
    from ..report.composite import write_composite_report
    st = open_store(store)
    echo_lines(written(lambda d: write_composite_report(st, study, d, arch_study), out))


@command(report_app, "grid", interrupted=KEPT, help="A metric against one or two swept keys (lines, or --heatmap), from the store.")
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
    st = open_store(store)
    echo_lines(written(lambda d: write_grid_report(st, study, x, y, metric, heatmap, d, where or []), out))
