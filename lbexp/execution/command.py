"""`lbexp run`'s logic (cli/run.py parses and prints): compose one config or expand a grid, label
it with its study, and hand it to runner.sweep."""

from ..config.compose import compose
from ..config.resolved import edit
from ..config.sweep import expand
from ..config.validate import check_label
from . import runner
from .executors import prestart


def configs(overrides, *, study=None, multirun=False, config_dir=None, yes=False, warm=False):
    """The composed configs: one, or the grid --multirun expands (yes: beyond runner.max_jobs).
    `study` (--study) is a label given as text: set on the composed configs, never parsed by Hydra.
    warm: start the workers' fork server while the grid is composed (a sweep about to run)."""
    if study is not None:
        check_label("--study", study, "study")
    if multirun:
        if warm:
            prestart(overrides)
        cfgs = [c for c, _ in expand(overrides, config_dir, force_size=yes)]
    else:
        cfgs = [compose(overrides, config_dir)]
    return cfgs if study is None else [edit(c, {"study": study}) for c in cfgs]


def run_configs(cfgs, store, *, multirun, quiet=False, **sweep):
    """Sweep `cfgs` into `store` with `sweep` (runner.Options' fields on top of runner.*): a single
    run (not multirun) in this process, without a progress line. Returns the Tally."""
    one = {} if multirun else {"executor": "serial"}
    options = runner.Options.from_config(cfgs[0], quiet=quiet or not multirun, **one, **sweep)
    return runner.sweep(cfgs, store, options)
