"""`lbexp tune`: choose gains (or any config values) by an Optuna study whose trials are sweeps.

A trial is a point of the search space; its value is a statistic (tune.statistic, default the
median) of each objective metric over the tuning seeds tune.seed_base .. + tune.seeds - 1. The
trial's runs go through runner.sweep like any sweep, into the store, content-addressed: a trial
that repeats a point costs nothing, and `lbexp ls --where tag.tune.study=NAME` lists them. A
diverged or failed run counts as the worst value (+inf), recorded in the trial, never raised.

The search grammar is the Hydra Optuna sweeper's (interval, tag(log, ...), int(...), choice,
range, a,b), parsed by Hydra's own override parser; the distribution it maps to follows that
sweeper's mapping, in Optuna's current distribution classes. A key may index a list
(`gains.gamma.0`), which Hydra's key grammar does not allow, so only the value goes through
Hydra's parser.

The study persists in `STORE/tune/studies.db` (Optuna's RDB storage on SQLite, load_if_exists,
created under a lock so that tuners starting together do not race on its schema): the same
command resumes it. A running trial sends a heartbeat every tune.heartbeat seconds; one whose
heartbeat is older than HEARTBEAT_GRACE intervals belongs to a tuner that was killed, and is
marked failed ("interrupted") and asked again, while a live tuner's trial (two tuners of one
study) is left alone. A tuner merges the summary, labels and tags parts its trials wrote every
MERGE_EVERY trials and when it stops, so a long study does not leave a part per trial. Reproducibility: before every ask the sampler is made anew with a seed
derived from tune.sampler_seed and the number of completed trials, so the sequence of points
depends on the completed history alone, not on how often the tuner was interrupted.
"""

import dataclasses
import hashlib
import json
import math
import time
import warnings

import numpy as np

from ..config.compose import compose, with_seed
from ..config.validate import validate
from ..errors import UserError

SEARCH_FUNCTIONS = ("interval(", "tag(", "choice(", "range(", "int(", "float(", "shuffle(")
STATISTICS = {"median": np.median, "mean": np.mean, "max": np.max}
LOCK = "tune/.lock"        # held while the storage is opened (its schema created) and a study created
HEARTBEAT_GRACE = 2        # heartbeat intervals without a beat after which a running trial is dead
MERGE_EVERY = 25           # trials between merges of the parts they wrote


# --- the search grammar ---------------------------------------------------------------------

def distribution(key, expr):
    """The Optuna distribution for one search expression (Hydra Optuna sweeper's grammar)."""
    import optuna.distributions as od
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep
    from hydra.errors import HydraException
    try:
        o = OverridesParser.create().parse_override(f"x={expr}")
    except HydraException as exc:
        raise UserError(f"cannot parse {expr!r}: {str(exc).splitlines()[0]}", key) from None
    if not o.is_sweep_override():
        raise UserError(f"{expr!r} is a value, not a distribution (interval(a,b), tag(log, interval(a,b)), "
                        f"int(interval(a,b)), choice(a,b,..), range(a,b,step))", key)
    v = o.value()
    if isinstance(v, IntervalSweep):
        lo, hi, log = v.start, v.end, "log" in v.tags
        if not lo < hi:
            raise UserError(f"{expr!r}: the interval is empty (needs low < high)", key)
        if log and lo <= 0:
            raise UserError(f"{expr!r}: a log interval needs low > 0", key)
        if isinstance(lo, int) and isinstance(hi, int):
            return od.IntDistribution(lo, hi, log=log)
        return od.FloatDistribution(float(lo), float(hi), log=log)
    if isinstance(v, RangeSweep):
        if v.step == 0:
            raise UserError(f"{expr!r}: a range's step must not be 0", key)
        if v.shuffle or any(isinstance(x, float) for x in (v.start, v.stop, v.step)):
            return od.CategoricalDistribution(list(o.sweep_iterator()))
        items = list(o.sweep_iterator())
        if not items:
            raise UserError(f"{expr!r}: the range is empty", key)
        return od.IntDistribution(int(items[0]), int(items[-1]), step=int(v.step))
    if isinstance(v, ChoiceSweep):
        items = list(o.sweep_iterator())
        if not all(isinstance(x, (str, int, float, bool, type(None))) for x in items):
            raise UserError(f"{expr!r}: a choice of plain values (numbers, strings, booleans, null)", key)
        return od.CategoricalDistribution(items)
    raise UserError(f"{expr!r} is not a distribution lbexp tune knows", key)


def is_search(arg):
    """Whether a command-line argument KEY=VALUE is a search expression (a sweep) rather than an override."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException
    key, eq, value = arg.partition("=")
    if not eq or key.startswith(("+", "~")):
        return False
    if value.strip().startswith(SEARCH_FUNCTIONS):   # malformed, but meant as one: distribution() names it
        return True
    try:
        return OverridesParser.create().parse_override(f"x={value}").is_sweep_override()
    except HydraException:
        return False


def set_key(cfg, key, value):
    """A copy of the config dict with the dotted `key` (list items by index: gains.gamma.0) set."""
    out = json.loads(json.dumps(cfg))
    node, parts = out, key.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise UserError(f"no item {part} in a list of {len(node)}", key)
            idx = int(part)
        elif isinstance(node, dict) and part in node:
            idx = part
        else:
            raise UserError("no such config key", key)
        if last:
            if isinstance(node[idx], (dict, list)):
                raise UserError("is a group, not a value", key)
            node[idx] = value
        else:
            node = node[idx]
    return out


def point(base, params):
    """The validated config of one point of the search space."""
    cfg = base
    for k, v in params.items():
        cfg = set_key(cfg, k, v)
    validate(cfg)
    return cfg


# --- the study ------------------------------------------------------------------------------

def check(cfg, space):
    """One-line errors for the tune.* settings and the search space, before anything runs."""
    from ..record.columns import MEASUREMENTS, METRICS
    t = cfg["tune"]
    for k in ("trials", "seeds", "heldout", "heartbeat"):
        if t[k] < 1:
            raise UserError(f"must be >= 1, got {t[k]}", f"tune.{k}")
    if t["seed_base"] < t["heldout"]:
        raise UserError(f"the tuning seeds {t['seed_base']}.. must not overlap the held-out seeds "
                        f"0..{t['heldout'] - 1} (raise tune.seed_base or lower tune.heldout)", "tune.seed_base")
    if t["timeout"] is not None and not t["timeout"] > 0:
        raise UserError(f"must be > 0 seconds, got {t['timeout']}", "tune.timeout")
    if t["statistic"] not in STATISTICS:
        raise UserError(f"unknown value {t['statistic']!r} (allowed: {', '.join(STATISTICS)})", "tune.statistic")
    allowed = [m for m in METRICS if m not in MEASUREMENTS + ("rhs_evals",)]   # what a controller achieves
    bad = [m for m in t["objectives"] if m not in allowed]
    if bad or not t["objectives"]:
        raise UserError(f"unknown metric {bad[0] if bad else None!r} (allowed: {', '.join(allowed)})", "tune.objectives")
    twice = sorted({m for m in t["objectives"] if t["objectives"].count(m) > 1})
    if twice:
        raise UserError(f"names {', '.join(twice)} more than once (each objective once)", "tune.objectives")
    if not space:
        raise UserError("nothing to search: give KEY=DISTRIBUTION, e.g. 'gains.ke=tag(log, interval(1, 100))'",
                        "tune.search")
    for k, d in space.items():      # both ends of every range must make a valid config
        ends = d.choices if hasattr(d, "choices") else (d.low, d.high)
        for v in ends:
            point(cfg, {k: v})


def space_of(cfg, cli_search, fixed=()):
    exprs = {k: v for k, v in {**cfg["tune"]["search"], **cli_search}.items() if k not in fixed}
    return {k: distribution(k, str(v)) for k, v in exprs.items()}, exprs


# a chosen trial this close to a bound of its search range (a share of the range, on the log scale
# for a log range) is flagged: the search space, not the controller, may be deciding the verdict
BOUND_SHARE = 0.01


def at_bounds(space, params):
    """[(key, 'lower' | 'upper', value)] for the chosen params within BOUND_SHARE of a range's end."""
    out = []
    for k, v in params.items():
        d = space.get(k)
        if d is None or not hasattr(d, "low") or not isinstance(v, (int, float)):
            continue
        log = bool(getattr(d, "log", False))
        f = (lambda z: math.log(z)) if log else (lambda z: z)
        span = f(d.high) - f(d.low)
        if span <= 0:
            continue
        if (f(v) - f(d.low)) / span < BOUND_SHARE:
            out.append((k, "lower", v))
        elif (f(d.high) - f(v)) / span < BOUND_SHARE:
            out.append((k, "upper", v))
    return out


def study_name(cfg, exprs, overrides):
    """The study's name: tune.name, else a digest of what defines the study (the overrides, the
    search, the objectives, statistic, seeds and sampler seed), so the same command resumes it."""
    t = cfg["tune"]
    if t["name"]:
        return t["name"]
    key = {"overrides": sorted(o for o in overrides if not o.startswith(("tune.trials=", "tune.timeout="))),
           "search": exprs, **{k: t[k] for k in ("objectives", "statistic", "seeds", "seed_base", "sampler_seed")}}
    return "tune-" + hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]


def storage_url(store):
    return f"sqlite:///{store.studies_db(create=True)}"


def _unreadable_db(store, exc):
    first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return UserError(f"{store.studies_db()} is not a study database Optuna can read ({type(exc).__name__}: "
                     f"{first[:200]}); move it away and tune again", "--store")


def storage(store, t):
    """The studies' storage, with heartbeats every tune.heartbeat seconds; opened under LOCK."""
    import optuna
    import sqlalchemy.exc
    url = storage_url(store)
    with store.lock(LOCK), warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            return optuna.storages.RDBStorage(url, heartbeat_interval=int(t["heartbeat"]),
                                              grace_period=HEARTBEAT_GRACE * int(t["heartbeat"]))
        except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.OptunaError, RuntimeError, ValueError) as exc:
            raise _unreadable_db(store, exc) from None


class Heartbeat:
    """Beats for one running trial from a thread while the trial's runs are computed."""

    def __init__(self, study, trial_id):
        import threading
        self.storage, self.trial_id = study._storage, trial_id
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True)

    def _beat(self):
        interval = self.storage.get_heartbeat_interval()
        while True:
            try:
                self.storage.record_heartbeat(self.trial_id)
            except Exception:      # a beat lost (the database busy) is retried; the grace period allows it
                pass
            if self.stop.wait(interval):
                return

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join()


def _sampler(t, n_done):
    import optuna
    seed = (int(t["sampler_seed"]) * 1_000_003 + n_done) % 2**32
    if len(t["objectives"]) > 1:
        # Optuna's default population (50) would leave a budget of tens of trials a random search:
        # a fifth of the budget gives five generations
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=max(4, int(t["trials"]) // 5))
    return optuna.samplers.TPESampler(seed=seed)


def open_study(store, name, t):
    import optuna
    import sqlalchemy.exc
    store.open_for_writing()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st = storage(store, t)
    try:
        with store.lock(LOCK):
            study = optuna.create_study(storage=st, study_name=name, load_if_exists=True,
                                        directions=["minimize"] * len(t["objectives"]), sampler=_sampler(t, 0))
    except sqlalchemy.exc.SQLAlchemyError as exc:
        raise _unreadable_db(store, exc) from None
    if len(study.directions) != len(t["objectives"]):
        raise UserError(f"study {name!r} exists with {len(study.directions)} objectives; name another (tune.name)",
                        "tune.objectives")
    _fail_stale(study)
    return study


def evaluate(store, cfg, params, t, tags, options):
    """(values, attrs): each objective's statistic over the tuning seeds, +inf for a diverged or
    failed run; attrs: run ids, counts of diverged and failed runs, and every objective's per-seed values."""
    from ..execution import runner
    base = point(cfg, params)
    seeds = range(t["seed_base"], t["seed_base"] + t["seeds"])
    cfgs = [with_seed(base, s) for s in seeds]
    opts = dataclasses.replace(options, tags=tuple(tags), quiet=True)
    tally = runner.sweep(cfgs, store, opts)
    if tally.busy:
        # runs another tuner of the study is computing (it asked the same point): wait for them, or
        # for its death, then run what is still missing; never count them as failed
        while any(not store.done(r) and store.in_flight(r) for r in tally.run_ids):
            time.sleep(0.1)
        tally = runner.sweep(cfgs, store, opts)
    if tally.refused:
        raise UserError(f"an input file changed while tuning: {tally.refused[0][1]}")
    df = store.summary(columns=["run_id", "status"] + list(t["objectives"])).set_index("run_id")
    rids = tally.run_ids
    stat = STATISTICS[t["statistic"]]
    values, per_seed = [], {}
    for m in t["objectives"]:
        xs = []
        for rid in rids:
            ok = rid in df.index and df.at[rid, "status"] == "ok" and math.isfinite(df.at[rid, m])
            xs.append(float(df.at[rid, m]) if ok else math.inf)
        per_seed[m] = xs
        values.append(float(stat(xs)))
    n_div = int(sum(1 for r in rids if r in df.index and df.at[r, "status"] == "diverged"))
    n_fail = int(sum(1 for r in rids if r not in df.index))
    return values, {"run_ids": rids, "diverged": n_div, "failed": n_fail, "per_seed": per_seed}


def tune(store, cfg, space, name, options, progress=None):
    """Run the study `name` until tune.trials trials are complete or tune.timeout has passed;
    returns the study."""
    t = cfg["tune"]
    study = open_study(store, name, t)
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
        if len(done) >= t["trials"]:
            break
        if t["timeout"] is not None and time.perf_counter() - start > t["timeout"]:
            break
        _fail_stale(study)      # trials of tuners killed meanwhile
        study.sampler = _sampler(t, len(done))
        with warnings.catch_warnings():     # Optuna warns that heartbeats are meant for optimize(): Heartbeat beats here
            warnings.filterwarnings("ignore", "Heartbeat of storage", UserWarning)
            trial = study.ask(space)
        # what the trial reads as if it never reports: a kill leaves it running, and the heartbeat,
        # once stale, fails it with this error; a trial that reports clears it
        trial.set_user_attr("error", "interrupted")
        params = {k: trial.params[k] for k in space}
        tags = (("tune.study", name), ("tune.trial", str(trial.number)))
        cfgs_labels = {**cfg, "study": name, "variant": f"trial{trial.number:04d}"}
        try:
            with Heartbeat(study, trial._trial_id):
                values, attrs = evaluate(store, cfgs_labels, params, t, tags, options)
        except BaseException as exc:
            _fail(study, trial, "interrupted" if isinstance(exc, KeyboardInterrupt) else str(exc) or type(exc).__name__)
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


def _fail_stale(study):
    """Fail the running trials whose heartbeat is stale (Optuna's fail_stale_trials, still marked
    experimental though unchanged since Optuna 2.9)."""
    import optuna
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def _fail(study, trial, error):
    import optuna
    from optuna.trial import TrialState
    try:
        trial.set_user_attr("error", error[:500])
        study.tell(trial, state=TrialState.FAIL)
    except optuna.exceptions.UpdateFinishedTrialError:
        pass


def pareto(study):
    """The completed trials no other completed trial dominates (Optuna's best_trials)."""
    return study.best_trials


# --- the fair comparison (experiment=fair_table1) --------------------------------------------

def choose(study, t, budget):
    """The trial a controller is judged at: the best for one objective; for several, the Pareto
    trial with the lowest first objective among those whose second does not exceed `budget`
    (the baseline's value at the paper's gains), else the Pareto trial with the lowest second."""
    front = study.best_trials
    if len(t["objectives"]) == 1:
        return study.best_trial
    within = [tr for tr in front if tr.values[1] <= budget]
    return min(within, key=lambda tr: tr.values[0]) if within else min(front, key=lambda tr: tr.values[1])


def fair(store, overrides, cli_search, config_dir, options, say=print):
    """Tune each controller of tune.controllers alone, with the same budget, then run every
    controller at its paper gains and at its chosen gains on the held-out seeds (labels: study
    cfg.study, variants CONTROLLER_paper and CONTROLLER_tuned), paired by seed; write the plan
    (STORE/tune/fair-STUDY.json) that `lbexp report fair` reads. Returns the plan."""
    from ..execution import runner
    base = compose(overrides, config_dir)
    t, label = base["tune"], base["study"]
    heldout = range(t["heldout"])
    plan = {"study": label, "objectives": t["objectives"], "statistic": t["statistic"], "trials": t["trials"],
            "tuning_seeds": [t["seed_base"], t["seed_base"] + t["seeds"] - 1], "heldout_seeds": [0, t["heldout"] - 1],
            "controllers": {}}
    paper_on_tuning, setups, studies = {}, {}, {}
    from ..config.validate import check_label
    for ctl, tuned_variant in t["controllers"].items():   # they name studies and variants
        check_label("tune.controllers", ctl, "controller")
        check_label("tune.controllers", tuned_variant, "variant")
    for ctl in t["fixed"]:
        if ctl not in t["controllers"]:
            raise UserError(f"names {ctl!r}, not one of tune.controllers ({', '.join(t['controllers'])})", "tune.fixed")
    for ctl, tuned_variant in t["controllers"].items():     # every check before anything is written
        cfg = compose(list(overrides) + [f"variant={tuned_variant}"], config_dir)
        space, exprs = space_of(cfg, cli_search, t["fixed"].get(ctl, ()))
        check(cfg, space)
        setups[ctl] = cfg, space, exprs, compose(list(overrides) + [f"variant={ctl}"], config_dir)
    for ctl, tuned_variant in t["controllers"].items():
        cfg, space, exprs, paper = setups[ctl]
        name = f"{study_name(cfg, exprs, list(overrides))}-{ctl}" if not t["name"] else f"{t['name']}-{ctl}"
        say(f"{ctl}: tuning {', '.join(space)} of variant {tuned_variant} ({t['trials']} trials, study {name})")
        studies[ctl] = tune(store, cfg, space, name, options, progress=_say_trial(say))
        # the paper's gains on the tuning seeds: the budget of the choice
        values, _ = evaluate(store, {**paper, "study": name, "variant": "paper"}, {}, t,
                             (("tune.study", name), ("tune.trial", "paper")), options)
        paper_on_tuning[ctl] = values
        plan["controllers"][ctl] = {"study": name, "tuned_variant": tuned_variant, "paper_variant": ctl,
                                    "search": exprs, "paper_on_tuning_seeds": values, "paper": _gains(paper)}
    first = next(iter(t["controllers"]))
    budget = paper_on_tuning[first][1] if len(t["objectives"]) > 1 else math.inf
    plan["budget"] = {"controller": first, "objective": t["objectives"][-1], "value": budget}
    for ctl, entry in plan["controllers"].items():
        cfg, _, _, paper = setups[ctl]
        best = choose(studies[ctl], t, budget)
        tuned = point(cfg, best.params)
        bounds = at_bounds(setups[ctl][1], best.params)
        entry.update(trial=best.number, params=best.params, values=best.values, tuned=_gains(tuned),
                     at_bounds=[list(b) for b in bounds])
        say(f"{ctl}: judged at trial {best.number} {_fmt_params(best.params)} -> "
            + ", ".join(f"{m} {v:.4g}" for m, v in zip(t["objectives"], best.values)))
        for k, side, v in bounds:
            say(f"{ctl}: warning: {k} = {v:.4g} is within {100 * BOUND_SHARE:g} % of its search range's {side} "
                "bound: the range, not the controller, may be what the verdict reflects")
        cfgs = [with_seed({**paper, "study": label, "variant": f"{ctl}_paper"}, s) for s in heldout]
        cfgs += [with_seed({**tuned, "study": label, "variant": f"{ctl}_tuned"}, s) for s in heldout]
        runner.sweep(cfgs, store, dataclasses.replace(options, tags=()))
    store.write_plan(label, plan)
    return plan


def _gains(cfg):
    g = cfg["gains"]
    return {"ke": g["ke"], "ks": g["ks"], "gamma": list(g["gamma"]), "gamma_switch": list(g["gamma_switch"])}


def _fmt_params(params):
    return " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def _say_trial(say):
    def f(number, params, values, attrs):
        if values is None:
            say(f"  trial {number}: {_fmt_params(params)}: {attrs['error']}")
            return
        extra = f" ({attrs['diverged']} diverged)" if attrs["diverged"] else ""
        say(f"  trial {number}: {_fmt_params(params)} -> " + ", ".join(f"{v:.4g}" for v in values) + extra)
    return f
