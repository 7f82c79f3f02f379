"""`lbexp tune`: choose gains (or any config values) by an Optuna study whose trials are sweeps.

A trial is a point of the search space (studies/search.py); its value is a statistic
(tune.statistic, default the median) of each objective metric over the tuning seeds
tune.seed_base .. + tune.seeds - 1. The trial's runs go through runner.sweep like any sweep, into
the store, content-addressed: a trial that repeats a point costs nothing, and `lbexp ls --where
tag.tune.study=NAME` lists them. A diverged or failed run counts as the worst value (+inf),
recorded in the trial, never raised.

The study persists in the store's studies database (trials.py), so the same command resumes it;
a trial left running by a tuner that was killed is marked failed ("interrupted") and its point
asked again, while a live tuner's trial (two tuners of one study) is left alone. A tuner merges the summary, labels and tags parts its trials
wrote every MERGE_EVERY trials and when it stops, so a long study does not leave a part per trial.
Reproducibility: before every ask the sampler is made anew with a seed derived from
tune.sampler_seed and the number of completed trials, so the sequence of points depends on the
completed history alone, not on how often the tuner was interrupted.
"""

import dataclasses
import hashlib
import json
import math
import time
import warnings

from ..config.resolved import edit
from ..errors import UserError
from ..status import Status
from . import trials
from .search import STATISTICS, point

MERGE_EVERY = 25           # trials between merges of the parts they wrote


def study_name(cfg, exprs, overrides):
    """The study's name: tune.name, else a digest of what defines the study (the overrides, the
    search, the objectives, statistic, seeds and sampler seed), so the same command resumes it."""
    t = cfg.tune
    if t.name:
        return t.name
    key = {"overrides": sorted(o for o in overrides if not o.startswith(("tune.trials=", "tune.timeout="))),
           "search": exprs, **{k: getattr(t, k) for k in ("objectives", "statistic", "seeds", "seed_base", "sampler_seed")}}
    return "tune-" + hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]


def _sampler(t, n_done):
    import optuna
    seed = (int(t.sampler_seed) * 1_000_003 + n_done) % 2**32
    if len(t.objectives) > 1:
        # Optuna's default population (50) would leave a budget of tens of trials a random search:
        # a fifth of the budget gives five generations
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=max(4, int(t.trials) // 5))
    return optuna.samplers.TPESampler(seed=seed)


def evaluate(store, cfg, params, t, tags, options):
    """(values, attrs): each objective's statistic over the tuning seeds, +inf for a diverged or
    failed run; attrs: run ids, counts of diverged and failed runs, and every objective's per-seed values."""
    from ..execution import runner
    base = point(cfg, params)
    seeds = range(t.seed_base, t.seed_base + t.seeds)
    cfgs = [edit(base, {"seed": s}) for s in seeds]
    opts = dataclasses.replace(options, tags=tuple(tags), quiet=True)
    tally = runner.sweep(cfgs, store, opts)
    if tally.busy:
        # runs another tuner of the study is computing (it asked the same point): wait for them, or
        # for its death, then run what is still missing; never count them as failed
        while any(not store.done(r) and store.claims.in_flight(r) for r in tally.run_ids):
            time.sleep(0.1)
        tally = runner.sweep(cfgs, store, opts)
    if tally.refused:
        raise UserError(f"an input file changed while tuning: {tally.refused[0][1]}")
    rows = tally.results(store, columns=["status", *t.objectives])
    rids = tally.run_ids
    stat = STATISTICS[t.statistic]
    values, per_seed = [], {}
    for m in t.objectives:
        xs = []
        for rid in rids:
            ok = rid in rows and rows[rid]["status"] == Status.OK and math.isfinite(rows[rid][m])
            xs.append(float(rows[rid][m]) if ok else math.inf)
        per_seed[m] = xs
        values.append(float(stat(xs)))
    n_div = int(sum(1 for r in rids if r in rows and rows[r]["status"] == Status.DIVERGED))
    n_fail = int(sum(1 for r in rids if r not in rows))
    return values, {"run_ids": rids, "diverged": n_div, "failed": n_fail, "per_seed": per_seed}


def tune(store, cfg, space, name, options, progress=None):
    """Run the study `name` until tune.trials trials are complete or tune.timeout has passed;
    returns the study."""
    t = cfg.tune
    study = trials.open_study(store, name, t, _sampler(t, 0))
    try:
        return _loop(store, cfg, space, name, options, progress, study, t)
    finally:
        store.merge_written()


def _loop(store, cfg, space, name, options, progress, study, t):
    import optuna
    from optuna.trial import TrialState
    start = time.perf_counter()
    while True:
        done = [tr for tr in study.get_trials(deepcopy=False) if tr.state == TrialState.COMPLETE]
        if len(done) >= t.trials:
            break
        if t.timeout is not None and time.perf_counter() - start > t.timeout:
            break
        trials.fail_stale(study)      # trials of tuners killed meanwhile
        study.sampler = _sampler(t, len(done))
        with warnings.catch_warnings():     # Optuna warns that heartbeats are meant for optimize(): Heartbeat beats here
            warnings.filterwarnings("ignore", "Heartbeat of storage", UserWarning)
            trial = study.ask(space)
        trials.beat(study, trial)
        # what the trial reads as if it never reports: a kill leaves it running, and the heartbeat,
        # once stale, fails it with this error; a trial that reports clears it (trials.trial_error)
        trial.set_user_attr("error", "interrupted")
        params = {k: trial.params[k] for k in space}
        tags = (("tune.study", name), ("tune.trial", str(trial.number)))
        cfgs_labels = edit(cfg, {"study": name, "variant": f"trial{trial.number:04d}"})
        try:
            with trials.Heartbeat(study, trial):
                values, attrs = evaluate(store, cfgs_labels, params, t, tags, options)
        except BaseException as exc:
            trials.fail(study, trial, "interrupted" if isinstance(exc, KeyboardInterrupt) else str(exc) or type(exc).__name__)
            raise
        try:
            for k, v in {**attrs, "error": None}.items():
                trial.set_user_attr(k, v)
            study.tell(trial, values)
        except optuna.exceptions.UpdateFinishedTrialError:
            # another tuner took this one for dead (its heartbeat was late): the runs are stored,
            # the trial stays failed, and its point is asked again
            if progress:
                progress(trial.number, params, None, {"error": "marked failed by another tuner"})
            continue
        if progress:
            progress(trial.number, params, values, attrs)
        if trial.number % MERGE_EVERY == MERGE_EVERY - 1:
            store.merge_written()
    return study


def format_params(params):
    return " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def say_trial(say):
    def f(number, params, values, attrs):
        if values is None:
            say(f"  trial {number}: {format_params(params)}: {attrs['error']}")
            return
        extra = f" ({attrs['diverged']} diverged)" if attrs["diverged"] else ""
        say(f"  trial {number}: {format_params(params)} -> " + ", ".join(f"{v:.4g}" for v in values) + extra)
    return f
