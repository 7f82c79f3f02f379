"""The fair comparison (experiment=fair_table1): each controller of tune.controllers tuned alone
with the same budget, then every controller run at its paper gains and at its chosen gains on the
held-out seeds 0 .. tune.heldout - 1, paired by seed; the plan `lbexp report fair` reads."""

import dataclasses
import hashlib
import math

from ..config.compose import compose
from ..config.resolved import edit
from ..errors import UserError
from ..store.tune_files import ControllerPlan, FairPlan
from .search import BOUND_SHARE, at_bounds, check, point, space_of
from .tune import evaluate, format_params, say_trial, study_name, tune


def controller_seed(sampler_seed, controller):
    """The sampler seed of one controller's tuning: tune.sampler_seed and the controller's name through
    sha256. One seed for all made every controller's sampler draw the same points (NSGA-II's random
    first generation, and every random choice after it), so that the chosen values coincided across
    controllers (the same Gamma(0) for dnn and dropout, the same k_s for dnn, frozen and feedback)."""
    digest = hashlib.sha256(f"{int(sampler_seed)}/{controller}".encode()).digest()
    return int.from_bytes(digest[:4], "big")


def choose(study, t, budget):
    """The trial a controller is judged at: the best for one objective; for several, the Pareto
    trial with the lowest first objective among those whose second does not exceed `budget`
    (the baseline's value at the paper's gains), else the Pareto trial with the lowest second."""
    front = study.best_trials
    if len(t.objectives) == 1:
        return study.best_trial
    within = [tr for tr in front if tr.values[1] <= budget]
    return min(within, key=lambda tr: tr.values[0]) if within else min(front, key=lambda tr: tr.values[1])


def fair(store, base, overrides, cli_search, config_dir, options, say=print):
    """Tune each controller of tune.controllers alone, with the same budget, then run every
    controller at its paper gains and at its chosen gains on the held-out seeds (labels: study
    base.study, variants CONTROLLER_paper and CONTROLLER_tuned), paired by seed; write the plan
    (TuneFiles.write_plan) that `lbexp report fair` reads. `base` is the config `overrides` compose
    to. Returns the FairPlan."""
    from ..execution import runner
    t, label = base.tune, base.study
    heldout = range(t.heldout)
    entries, paper_on_tuning, setups, studies = {}, {}, {}, {}
    from ..config.validate import check_label
    for ctl, tuned_variant in t.controllers.items():   # they name studies and variants
        check_label("tune.controllers", ctl, "controller")
        check_label("tune.controllers", tuned_variant, "variant")
    for ctl in t.fixed:
        if ctl not in t.controllers:
            raise UserError(f"names {ctl!r}, not one of tune.controllers ({', '.join(t.controllers)})", "tune.fixed")
    for ctl, tuned_variant in t.controllers.items():     # every check before anything is written
        cfg = compose(list(overrides) + [f"variant={tuned_variant}"], config_dir)
        cfg = edit(cfg, {"tune.sampler_seed": controller_seed(t.sampler_seed, ctl)})
        space, exprs = space_of(cfg, cli_search, t.fixed.get(ctl, ()))
        check(cfg, space)
        setups[ctl] = cfg, space, exprs, compose(list(overrides) + [f"variant={ctl}"], config_dir)
    for ctl, tuned_variant in t.controllers.items():
        cfg, space, exprs, paper = setups[ctl]
        name = f"{study_name(cfg, exprs, list(overrides))}-{ctl}" if not t.name else f"{t.name}-{ctl}"
        say(f"{ctl}: tuning {', '.join(space)} of variant {tuned_variant} ({t.trials} trials, study {name})")
        studies[ctl] = tune(store, cfg, space, name, options, progress=say_trial(say))
        # the paper's gains on the tuning seeds: the budget of the choice
        values, _ = evaluate(store, edit(paper, {"study": name, "variant": "paper"}), {}, t,
                             (("tune.study", name), ("tune.trial", "paper")), options)
        paper_on_tuning[ctl] = values
        entries[ctl] = {"study": name, "tuned_variant": tuned_variant, "paper_variant": ctl,
                        "sampler_seed": cfg.tune.sampler_seed,
                        "search": exprs, "paper_on_tuning_seeds": values, "paper": _gains(paper)}
    first = next(iter(t.controllers))
    budget = paper_on_tuning[first][1] if len(t.objectives) > 1 else math.inf
    for ctl, entry in entries.items():
        cfg, _, _, paper = setups[ctl]
        best = choose(studies[ctl], t, budget)
        tuned = point(cfg, best.params)
        bounds = at_bounds(setups[ctl][1], best.params)
        entry.update(trial=best.number, params=best.params, values=best.values, tuned=_gains(tuned),
                     at_bounds=[list(b) for b in bounds])
        say(f"{ctl}: judged at trial {best.number} {format_params(best.params)} -> "
            + ", ".join(f"{m} {v:.4g}" for m, v in zip(t.objectives, best.values)))
        for k, side, v in bounds:
            say(f"{ctl}: warning: {k} = {v:.4g} is within {100 * BOUND_SHARE:g} % of its search range's {side} "
                "bound: the range, not the controller, may be what the verdict reflects")
        cfgs = [edit(paper, {"study": label, "variant": f"{ctl}_paper", "seed": s}) for s in heldout]
        cfgs += [edit(tuned, {"study": label, "variant": f"{ctl}_tuned", "seed": s}) for s in heldout]
        runner.sweep(cfgs, store, dataclasses.replace(options, tags=()))
    plan = FairPlan(study=label, objectives=list(t.objectives), statistic=t.statistic, trials=t.trials,
                    tuning_seeds=[t.seed_base, t.seed_base + t.seeds - 1], heldout_seeds=[0, t.heldout - 1],
                    controllers={ctl: ControllerPlan(**e) for ctl, e in entries.items()},
                    budget={"controller": first, "objective": t.objectives[-1], "value": budget})
    store.tune.write_plan(label, plan)
    return plan


def _gains(cfg):
    g = cfg.gains
    return {"ke": g.ke, "ks": g.ks, "gamma": list(g.gamma), "gamma_switch": list(g.gamma_switch)}
