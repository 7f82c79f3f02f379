"""`lbexp tune`: an Optuna study of sweeps, or the fair comparison (experiment=fair_table1)."""

import shlex
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..config.cost import yes_help
from .app import DEFAULT_STORE, StoreOpt, command, need_optuna


@command(interrupted="finished runs and trials are stored; the same command resumes",
         help="Tune config values with Optuna: OVERRIDES fix the configuration, SEARCH arguments "
              "(KEY=interval(a,b), tag(log, interval(a,b)), int(interval(a,b)), choice(..), range(..), a,b) "
              "span the space; trials are sweeps over tune.seeds tuning seeds, stored like any run. "
              "experiment=fair_table1 tunes each controller and compares them on held-out seeds.")
def tune(
    args: Annotated[Optional[List[str]], typer.Argument(help="Overrides and KEY=DISTRIBUTION search expressions.")] = None,
    store: StoreOpt = DEFAULT_STORE,
    yes: Annotated[bool, typer.Option("--yes", help=yes_help(grid=False))] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No line per trial.")] = False,
    config_dir: Annotated[Optional[Path], typer.Option("--config-dir", help="Your own config directory, searched first.")] = None,
):
    need_optuna()
    from ..store import Store
    from ..studies import tune as tn
    from ..studies.tune_command import tune_command
    args = list(args or [])
    say = (lambda s: None) if quiet else (lambda s: typer.echo(s, err=True))
    st = Store(store)
    result = tune_command(st, args, str(config_dir) if config_dir else None, say, yes=yes,
                    command=shlex.join(["lbexp", "tune", *args]))
    if result.plan is not None:
        typer.echo(f"fair comparison {result.name!r} stored; lbexp report fair --study {result.name}")
        return 0
    for tr in result.best:
        typer.echo(f"{'best' if len(result.objectives) == 1 else 'pareto'} trial {tr.number}: "
                   f"{tn.format_params(tr.params)} -> " + ", ".join(f"{m} {v:.4g}" for m, v in zip(result.objectives, tr.values)))
    typer.echo(f"study {result.name} in {st.tune.studies_db()}; its runs: lbexp ls --where tag.tune.study={result.name}")
    return 0
