"""`lbexp tune`'s one function: an Optuna study of sweeps (tune.py), or the fair comparison
(fair.py) when tune.controllers is set. Above both, so neither imports the other's caller."""

from dataclasses import dataclass

from ..config.compose import compose
from ..execution import runner
from ..execution.executors import prestart
from .fair import fair
from .search import check, is_search, space_of
from .tune import say_trial, study_name, tune


@dataclass(frozen=True)
class Trial:
    """A completed trial as `lbexp tune` reports it."""
    number: int
    params: dict
    values: tuple


@dataclass(frozen=True)
class TuneResult:
    """What `lbexp tune` did: a study's best trials (its Pareto front for several objectives), or
    (experiment=fair_table1) the fair comparison's plan."""
    name: str
    objectives: tuple
    best: tuple = ()           # Trial, sorted by values
    plan: object = None        # the fair comparison's FairPlan (store/tune_files.py), else None


def tune_command(store, args, config_dir, say, **flags):
    """`lbexp tune ARGS`: overrides and search expressions told apart, the config composed once,
    then one study, or the fair comparison when tune.controllers is set. `flags` are
    runner.Options fields (yes, command). Returns a TuneResult."""
    search = dict(a.split("=", 1) for a in args if is_search(a))
    overrides = [a for a in args if not is_search(a)]
    cfg = compose(overrides, config_dir)
    options = runner.Options.from_config(cfg, quiet=True, **flags)
    prestart(overrides)
    t = cfg.tune
    if t.controllers:
        plan = fair(store, cfg, overrides, search, config_dir, options, say)
        return TuneResult(name=plan.study, objectives=tuple(t.objectives), plan=plan)
    space, exprs = space_of(cfg, search)
    check(cfg, space)
    name = study_name(cfg, exprs, overrides)
    say(f"study {name}: {len(space)} parameters, {t.trials} trials of {t.seeds} seeds")
    study = tune(store, cfg, space, name, options, progress=say_trial(say))
    best = sorted((Trial(tr.number, dict(tr.params), tuple(tr.values)) for tr in study.best_trials),
                  key=lambda tr: tr.values)
    return TuneResult(name=name, objectives=tuple(t.objectives), best=tuple(best))
