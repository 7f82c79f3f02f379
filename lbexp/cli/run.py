"""The commands that run simulations: `lbexp run` (one, or a sweep with --multirun) and `lbexp converge`
(a step-size study: sweeps at dt, dt/2, dt/4, then their comparison)."""

import shlex
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..config.cost import yes_help
from .app import DEFAULT_STORE, StoreOpt, command, echo_lines, parse_tags


def _groups_help():
    from ..config import conf_dir
    root = Path(conf_dir())
    lines = []
    for d in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("_")):
        opts = sorted(f.stem for f in d.glob("*.yaml"))
        if opts:
            lines.append(f"{d.name}={'|'.join(opts)}")
    return "Config groups: " + "   ".join(lines) + ".   Any key: KEY=VALUE (e.g. network.width=20 solver.dt=5e-5)."


@command(interrupted="finished runs are stored; the unfinished ones are not",
         help="Run one simulation, or a sweep with --multirun. " + _groups_help())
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
    yes: Annotated[bool, typer.Option("--yes", help=yes_help())] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress line.")] = False,
    config_dir: Annotated[Optional[Path], typer.Option("--config-dir", help="Your own config directory, searched first.")] = None,
):
    from ..config.validate import check_text
    overrides = list(overrides or [])
    cdir = str(config_dir) if config_dir else None
    # the command as lbexp understood it (recorded with each run): what was run, not how it was spelt
    flags = [f for f, on in (("--multirun", multirun), ("--force", force), ("--rerun-failed", rerun_failed),
                             ("--fail-fast", fail_fast), ("--yes", yes)) if on]
    extra = (["--study", study] if study is not None else []) + [a for t in (tag or []) for a in ("--tag", t)] \
        + (["--note", note] if note is not None else []) + (["--config-dir", cdir] if cdir else [])
    tags = parse_tags(tag or [], "--tag")
    if note is not None:
        check_text("--note", note)
        tags.append(("note", note))
    return run_job(overrides, store, study=study, multirun=multirun, print_cfg=cfg, quiet=quiet, config_dir=cdir,
                   sweep=dict(force=force, rerun_failed=rerun_failed, fail_fast=fail_fast, yes=yes, tags=tuple(tags),
                              command=shlex.join(["lbexp", "run", *flags, *overrides, *extra])))


def run_job(overrides, store_dir, *, study, multirun, print_cfg, quiet, config_dir, sweep):
    """execution.command's configs, printed (--cfg) or swept into the store, and what it says of the outcome."""
    from ..execution import command
    from ..store import Store

    st = Store(store_dir)                      # a bad --store fails before anything runs
    cfgs = command.configs(overrides, study=study, multirun=multirun, config_dir=config_dir, yes=sweep["yes"],
                           warm=not print_cfg)
    if print_cfg:
        echo_lines(command.config_texts(cfgs))
        return 0
    tally = command.run_configs(cfgs, st, multirun=multirun, quiet=quiet, **sweep)
    said, code = command.outcome(st, tally, multirun)
    for line, to_stderr in said:
        typer.echo(line, err=to_stderr)
    return code


@command(help="Step-size study: rerun a configuration over seeds at dt, dt/2, dt/4; compare distributions.")
def converge(
    overrides: Annotated[Optional[List[str]], typer.Argument(help="Hydra overrides of the base configuration.")] = None,
    seeds: Annotated[int, typer.Option(help="Seeds per step size.")] = 10,
    store: StoreOpt = DEFAULT_STORE,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
    yes: Annotated[bool, typer.Option("--yes", help=yes_help(grid=False))] = False,
):
    from ..studies.convergence import study
    overrides = list(overrides or [])
    command = shlex.join(["lbexp", "converge", *overrides, f"--seeds={seeds}", *(["--yes"] if yes else [])])
    typer.echo(study(overrides, seeds, store, quiet, command=command, yes=yes))
