"""`lbexp tune`: the search grammar, trials as stored sweeps, resume after SIGKILL, reproducibility
with a fixed sampler seed, held-out seeds disjoint from the tuning seeds, the fair comparison."""

import math
import os
import signal
import subprocess
import sys
import time
import types

import pytest
from typer.testing import CliRunner

from lbexp.cli import app
from lbexp.config.compose import compose
from lbexp.errors import UserError
from lbexp.store import Store
from lbexp.store.tune_files import TuneFiles
from lbexp.studies import search, trials
from lbexp.studies import tune as tn

optuna = pytest.importorskip("optuna")
R = CliRunner()
TINY = ["horizon=0.2", "offtraj.points=0", "tune.seeds=2"]
SEARCH = ["gains.ke=tag(log, interval(1, 100))", "gains.ks=interval(0, 5)"]


@pytest.mark.parametrize("expr, kind, attrs", [
    ("interval(0, 5)", "FloatDistribution", {"low": 0.0, "high": 5.0, "log": False}),
    ("tag(log, interval(1, 100))", "FloatDistribution", {"low": 1.0, "high": 100.0, "log": True}),  # floats, as in Hydra
    ("tag(log, interval(1.0, 100.0))", "FloatDistribution", {"low": 1.0, "high": 100.0, "log": True}),
    ("int(interval(2, 9))", "IntDistribution", {"low": 2, "high": 9}),
    ("choice(tanh, sigmoid)", "CategoricalDistribution", {"choices": ("tanh", "sigmoid")}),
    ("tanh,sigmoid", "CategoricalDistribution", {"choices": ("tanh", "sigmoid")}),
    ("range(2, 11, 2)", "IntDistribution", {"low": 2, "high": 10, "step": 2}),
    ("range(0.1, 0.4, 0.1)", "CategoricalDistribution", {}),
])
def test_the_grammar_is_the_hydra_optuna_sweepers(expr, kind, attrs):
    d = search.distribution("k", expr)
    assert type(d).__name__ == kind
    for k, v in attrs.items():
        assert getattr(d, k) == v
    assert search.is_search(f"k={expr}")


@pytest.mark.parametrize("expr, says", [("interval(1", "cannot parse"), ("3", "a value, not a distribution"),
                                        ("interval(5, 1)", "empty"), ("tag(log, interval(0, 1))", "low > 0")])
def test_a_bad_expression_is_one_line_naming_it(expr, says):
    with pytest.raises(UserError, match=says) as exc:
        search.distribution("gains.ke", expr)
    assert exc.value.key == "gains.ke" and "\n" not in str(exc.value)


def test_overrides_and_search_are_told_apart():
    assert not search.is_search("gains.ke=3") and not search.is_search("variant=dnn") and search.is_search("gains.ke=interval(1")


def test_keys_may_index_lists_and_are_checked():
    cfg = compose([])
    assert search.point(cfg, {"gains.gamma.1": 7.0}).gains.gamma == (100.0, 7.0)
    for bad in ("gains.gamma.5", "gains.kx", "gains"):
        with pytest.raises(UserError):
            search.point(cfg, {bad: 1.0})


def test_settings_are_checked_before_anything_runs(tmp_path):
    for extra, key in ((["tune.seed_base=10"], "tune.seed_base"), (["tune.objectives=[nope]"], "tune.objectives"),
                       (["tune.seed_base=29"], "tune.seed_base"),        # heldout - 1: seed 29 is held out
                       (["tune.objectives=[e_rms,e_rms]"], "tune.objectives"), (["tune.heartbeat=0"], "tune.heartbeat"),
                       (["gains.ke=range(0,10,0)"], "gains.ke"),
                       (["tune.statistic=mode"], "tune.statistic"), (["tune.trials=0"], "tune.trials"),
                       (["gains.ke=interval(-5, 1)"], "gains.ke")):
        r = R.invoke(app, ["tune", *TINY, *SEARCH[1:], *extra, "--store", str(tmp_path / "s")])
        assert r.exit_code == 2 and key in r.output and r.output.count("\n") == 1, (extra, r.output)
    assert not (tmp_path / "s").exists()                   # nothing written


def _study(store, name):
    db = store / "tune" / TuneFiles.STUDIES_DB                   # read only: creates nothing in the store
    s = optuna.load_study(study_name=name, storage=f"sqlite:///{db}")
    return [(t.params, t.values) for t in s.trials if t.state.name == "COMPLETE"]


def _tune(store, *extra):
    r = R.invoke(app, ["tune", *TINY, *SEARCH, "tune.name=t", *extra, "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    return r


def test_a_tiny_tune_end_to_end_stores_its_trials_runs(tmp_path):
    r = _tune(tmp_path / "a", "tune.trials=3")
    assert "best trial" in r.output
    trials = _study(tmp_path / "a", "t")
    assert len(trials) == 3 and all(math.isfinite(v[0]) for _, v in trials)
    st = Store(tmp_path / "a")
    runs = st.runs()
    assert set(runs["seed"]) == {1000, 1001}                # the tuning seeds
    ls = R.invoke(app, ["ls", "--store", str(tmp_path / "a"), "--where", "tag.tune.study=t", "--format", "csv"])
    assert ls.exit_code == 0 and ls.output.count("\n") == 1 + len(runs)
    # a number-like tag value (this once failed on a read-only array in store/select.py)
    one = R.invoke(app, ["ls", "--store", str(tmp_path / "a"), "--where", "tag.tune.trial=0", "--format", "csv"])
    assert one.exit_code == 0 and one.output.count("\n") == 1 + 2, one.output
    _tune(tmp_path / "a", "tune.trials=3")                 # complete already: no new trial, no new run
    assert len(_study(tmp_path / "a", "t")) == 3 and len(Store(tmp_path / "a").runs()) == len(runs)


def test_a_fixed_sampler_seed_reproduces_the_trials(tmp_path):
    _tune(tmp_path / "a", "tune.trials=4")
    _tune(tmp_path / "b", "tune.trials=4")
    assert _study(tmp_path / "a", "t") == _study(tmp_path / "b", "t")
    # issue 24: a sampler seeded alike for every trial asks one point four times, reproducibly
    points = [tuple(sorted(p.items())) for p, _ in _study(tmp_path / "a", "t")]
    assert len(set(points)) == 4, points
    _tune(tmp_path / "c", "tune.trials=4", "tune.sampler_seed=1")
    assert _study(tmp_path / "c", "t") != _study(tmp_path / "a", "t")


def test_two_objectives_give_a_pareto_front(tmp_path):
    r = _tune(tmp_path / "a", "tune.trials=4", "tune.objectives=[e_rms,u_paper]")
    assert "pareto trial" in r.output
    assert all(len(v) == 2 for _, v in _study(tmp_path / "a", "t"))


def test_a_diverged_run_is_the_worst_value_recorded_not_raised(tmp_path):
    r = R.invoke(app, ["tune", "horizon=0.8", "solver=euler", "solver.dt=0.05", "record.interval=0.05",
                       "offtraj.points=0", "projection=none", "solver.max_state=40", "tune.seeds=2", "tune.trials=2",
                       "tune.name=d", "gains.ks=interval(0, 1)", "--store", str(tmp_path / "d"), "-q"])
    assert r.exit_code == 0, r.output
    s = optuna.load_study(study_name="d", storage=trials.storage_url(Store(tmp_path / "d")))
    done = [t for t in s.trials if t.state.name == "COMPLETE"]
    assert len(done) == 2 and any(t.user_attrs["diverged"] for t in done)
    assert any(math.isinf(x) for t in done for x in t.user_attrs["per_seed"]["e_rms"])


def test_a_trial_killed_while_it_reported_reads_interrupted():
    # CI caught a kill between clearing the error and telling the values: the stale trial failed
    # with error None; trial_error names it, and leaves completed and raised trials as they are
    from optuna.trial import TrialState, create_trial
    assert trials.trial_error(create_trial(state=TrialState.FAIL, user_attrs={"error": None})) == "interrupted"
    assert trials.trial_error(create_trial(state=TrialState.FAIL, user_attrs={})) == "interrupted"
    assert trials.trial_error(create_trial(state=TrialState.FAIL, user_attrs={"error": "boom"})) == "boom"
    assert trials.trial_error(create_trial(state=TrialState.COMPLETE, value=1.0, user_attrs={"error": None})) is None


def test_a_dead_tuners_trial_fails_as_interrupted_on_resume_and_none_stays_running(tmp_path):
    """The default suite's twin of the slow kill-and-resume test (issue 46): a trial a tuner asked and
    never told, its last heartbeat older than the grace period, is what a killed tuner leaves; the
    next `lbexp tune` of the study fails it as interrupted, leaves no trial RUNNING, and completes the
    trials it was asked for."""
    store = tmp_path / "s"
    _tune(store, "tune.trials=1", "tune.heartbeat=1")
    url = trials.storage_url(Store(store))
    storage = optuna.storages.RDBStorage(url, heartbeat_interval=1, grace_period=trials.HEARTBEAT_GRACE)
    study = optuna.load_study(study_name="t", storage=storage)
    dead = study.ask()                       # a killed tuner's trial: asked, one beat, never told
    trials.beat(study, dead)
    unbeaten = study.ask()                   # killed between its ask and its first beat: no beat at all
    time.sleep(trials.UNBEATEN_GRACES * trials.HEARTBEAT_GRACE * 1 + 1.0)
    _tune(store, "tune.trials=2", "tune.heartbeat=1")
    s = optuna.load_study(study_name="t", storage=url)
    states = [t.state.name for t in s.trials]
    assert states.count("COMPLETE") == 2 and "RUNNING" not in states, states
    failed = [t for t in s.trials if t.state.name == "FAIL"]
    assert [t.number for t in failed] == [dead.number, unbeaten.number]
    assert all(trials.trial_error(t) == "interrupted" for t in failed)


def test_a_tuner_killed_mid_trial_leaves_it_failed_as_interrupted_after_resume(tmp_path):
    """The fast twin of the slow kill-and-resume test, with a real tuner killed mid-trial (its own
    heartbeats, not the test's): after the resume, the killed trial alone is FAIL, reading interrupted,
    and none is RUNNING."""
    store = tmp_path / "k"
    args = [sys.executable, "-m", "lbexp", "tune", *TINY, *SEARCH, "tune.name=k", "tune.heartbeat=1", "-q",
            "--store", str(store)]
    proc = subprocess.Popen(args + ["tune.trials=2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120            # the first trial's first run stored: the tuner is mid-trial
    while time.time() < deadline and not list((store / "trajectories").glob("*.parquet")):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    # its last beat is stale now, or, killed before its first beat, it is old enough to be dead
    time.sleep(trials.UNBEATEN_GRACES * trials.HEARTBEAT_GRACE * 1 + 1.5)
    assert subprocess.run(args + ["tune.trials=1"], capture_output=True).returncode == 0
    s = optuna.load_study(study_name="k", storage=trials.storage_url(Store(store)))
    states = [t.state.name for t in s.trials]
    assert "RUNNING" not in states and states.count("COMPLETE") >= 1, states
    failed = [t for t in s.trials if t.state.name == "FAIL"]
    assert len(failed) == 1 and trials.trial_error(failed[0]) == "interrupted", states


@pytest.mark.slow   # a stress test of tens of seconds: python -m pytest -m slow
def test_resume_after_sigkill_gives_the_uninterrupted_sequence(tmp_path):
    args = [sys.executable, "-m", "lbexp", "tune", *TINY, *SEARCH, "tune.name=k", "tune.trials=6", "tune.heartbeat=1",
            "-q"]
    killed = tmp_path / "killed"
    proc = subprocess.Popen(args + ["--store", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    # watch the store's run files, not the study: opening the SQLite file while the tuner creates
    # its tables races with it; 5 runs of 2-seed trials is mid-way through the third trial
    deadline = time.time() + 180
    while time.time() < deadline and len(list((killed / "trajectories").glob("*.parquet"))) < 5:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 1 <= len(_study(killed, "k")) < 6
    time.sleep(trials.HEARTBEAT_GRACE * 1 + 1.5)       # the killed trial's heartbeat is stale now
    assert subprocess.run(args + ["--store", str(killed)], capture_output=True).returncode == 0
    clean = tmp_path / "clean"
    assert subprocess.run(args + ["--store", str(clean)], capture_output=True).returncode == 0
    assert _study(killed, "k") == _study(clean, "k")
    s = optuna.load_study(study_name="k", storage=f"sqlite:///{killed / 'tune' / TuneFiles.STUDIES_DB}")
    # issue 24: the check was vacuous when no trial failed: the killed trial, and it alone, failed
    failed = [t for t in s.trials if t.state.name == "FAIL"]
    assert len(failed) == 1 and trials.trial_error(failed[0]) == "interrupted", [(t.state, t.user_attrs) for t in s.trials]
    assert all(t.user_attrs["error"] is None for t in s.trials if t.state.name == "COMPLETE")
    assert not [t for t in s.trials if t.state.name == "RUNNING"]
    v = R.invoke(app, ["verify", "--store", str(killed)])
    assert v.exit_code == 0, v.output


def test_the_fair_comparison_end_to_end(tmp_path):
    store = tmp_path / "f"
    r = R.invoke(app, ["tune", "experiment=fair_table1", "horizon=0.2", "offtraj.points=0", "tune.trials=3",
                       "tune.seeds=2", "tune.heldout=3", "--store", str(store), "-q"])
    assert r.exit_code == 0, r.output
    runs = Store(store).runs()
    judged = runs[runs["study"] == "fair_table1"]
    assert sorted(set(judged["variant"])) == ["dnn_paper", "dnn_tuned", "dropout_paper", "dropout_tuned",
                                              "feedback_paper", "feedback_tuned", "frozen_paper", "frozen_tuned"]
    assert (runs[runs["variant"] == "frozen_tuned"]["gains.gamma"] == "[0.0]").all()       # no Gamma searched
    assert set(judged["seed"]) == {0, 1, 2}                 # the held-out seeds
    tuning = runs[runs["study"].str.startswith("tune-")]
    assert set(tuning["seed"]) == {1000, 1001} and not set(tuning["seed"]) & set(judged["seed"])
    out = tmp_path / "rep"
    rep = R.invoke(app, ["report", "fair", "--store", str(store), "--out", str(out)])
    assert rep.exit_code == 0, rep.output
    text = (out / "fair.md").read_text()
    # three verdicts, then each controller against the two null baselines on each metric
    assert "Verdicts" in text and text.count("- **") == 3 + 2 * 3 and (out / "pareto.png").stat().st_size > 0
    assert "Against the null baselines" in text
    missing = R.invoke(app, ["report", "fair", "--store", str(store), "--study", "nope"])
    assert missing.exit_code == 2
    # the plan is typed, and reads back as it was written
    from lbexp.store.tune_files import FairPlan
    st = Store(store)
    plan = st.tune.read_plan("fair_table1")
    assert isinstance(plan, FairPlan) and list(plan.controllers) == ["dnn", "dropout", "frozen", "feedback"]
    assert FairPlan.from_json(plan.to_json()) == plan and plan.heldout_seeds == [0, 2]
    assert plan.controllers["frozen"].search.keys() == {"gains.ke", "gains.ks"}
    # each controller's sampler its own seed, from its name: four controllers, four seeds, each study's own
    from lbexp.studies.fair import controller_seed
    seeds = {c: e.sampler_seed for c, e in plan.controllers.items()}
    assert seeds == {c: controller_seed(0, c) for c in seeds} and len(set(seeds.values())) == 4
    assert all(f"{c} {s}" in text for c, s in seeds.items())
    # with one seed for all, every controller's first trial drew the same point in the keys they share
    import optuna
    first = {c: optuna.load_study(study_name=e.study, storage=f"sqlite:///{st.tune.studies_db()}").trials[0].params
             for c, e in plan.controllers.items()}
    assert first["dnn"]["gains.ke"] != first["dropout"]["gains.ke"] != first["frozen"]["gains.ke"]
    assert first["frozen"]["gains.ks"] != first["feedback"]["gains.ks"]
    # the best-so-far curve follows the rule a controller is judged by
    from lbexp.report.fair import best_so_far
    trials = [types.SimpleNamespace(number=i, values=v) for i, v in enumerate([(3.0, 9.0), (2.0, 11.0), (2.5, 8.0),
                                                                               (1.0, 10.0)])]
    assert best_so_far(trials, ["e_rms", "u_paper"], 10.0)[1] == [3.0, 3.0, 2.5, 1.0]
    assert best_so_far(trials, ["e_rms"], math.inf)[1] == [3.0, 2.0, 2.0, 1.0]
    assert (out / "best_so_far.png").stat().st_size > 0
    st.tune.plan_path("fair_table1").write_text('{"study": "fair_table1"}')       # valid JSON, not a plan
    bad = R.invoke(app, ["report", "fair", "--store", str(store), "--out", str(out)])
    assert bad.exit_code == 2 and "is not a readable plan" in bad.output and bad.output.count("\n") == 1, bad.output


def test_a_timeout_bounds_the_study(tmp_path):
    _tune(tmp_path / "a", "tune.trials=50", "tune.timeout=1.5")
    assert 1 <= len(_study(tmp_path / "a", "t")) < 50        # no trial starts after the timeout


def test_a_chosen_trial_at_a_search_bound_is_flagged():
    space = {"a": search.distribution("a", "tag(log, interval(0.001, 1000.0))"), "b": search.distribution("b", "interval(0.0, 5.0)")}
    # 1 % of the log range [1e-3, 1e3] is a factor 10^0.06 = 1.148 from the lower end
    assert search.at_bounds(space, {"a": 0.00114, "b": 2.5}) == [("a", "lower", 0.00114)]
    assert search.at_bounds(space, {"a": 0.00116, "b": 2.5}) == []
    assert search.at_bounds(space, {"a": 1.0, "b": 4.96}) == [("b", "upper", 4.96)]
    assert search.at_bounds(space, {"a": 1.0, "b": 4.94}) == []
    assert search.at_bounds(space, {"a": 1.0, "b": 0.04}) == [("b", "lower", 0.04)]


def test_the_tuning_seeds_may_start_right_after_the_held_out_ones():
    space, _ = search.space_of(compose([]), {"gains.ks": "interval(0, 5)"})
    search.check(compose(["tune.seed_base=30", "tune.heldout=30"]), space)          # seeds 30.. against 0..29: disjoint
    with pytest.raises(UserError, match="tune.seed_base: the tuning seeds 29.. must not overlap the held-out seeds 0..29"):
        search.check(compose(["tune.seed_base=29", "tune.heldout=30"]), space)


def _popen(store, *extra):
    args = [sys.executable, "-m", "lbexp", "tune", *TINY, *SEARCH, *extra, "-q", "--store", str(store)]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def test_a_live_trial_of_another_tuner_is_left_running(tmp_path):
    """The fast twin of the slow two-tuners test: a trial another tuner is computing (its
    heartbeats fresh, from a thread here) is neither failed nor taken by a second tuner of the
    study, which completes its own trials beside it."""
    import threading
    store = tmp_path / "s"
    _tune(store, "tune.trials=1", "tune.heartbeat=1")
    url = trials.storage_url(Store(store))
    storage = optuna.storages.RDBStorage(url, heartbeat_interval=1, grace_period=trials.HEARTBEAT_GRACE)
    study = optuna.load_study(study_name="t", storage=storage)
    live = study.ask()
    trials.beat(study, live)                 # as a tuner marks the trial it asked (studies/tune.py)
    live.set_user_attr("error", "interrupted")
    stop = threading.Event()

    def beating():
        while not stop.is_set():
            trials.beat(study, live)
            stop.wait(0.2)
    thread = threading.Thread(target=beating, daemon=True)
    thread.start()
    try:
        time.sleep(trials.HEARTBEAT_GRACE + 1.0)        # older than the grace, were it not beating
        # the second tuner in its own process, as it would be: in this one, its compilations would
        # hold the GIL for seconds and starve the beating thread
        second = _popen(store, "tune.name=t", "tune.trials=2", "tune.heartbeat=1")
        out = second.communicate(timeout=300)
        assert second.returncode == 0, out[1].decode()[-2000:]
    finally:
        stop.set()
        thread.join()
    s = optuna.load_study(study_name="t", storage=url)
    by_number = {t.number: t.state.name for t in s.trials}
    assert by_number[live.number] == "RUNNING", by_number
    assert list(by_number.values()).count("COMPLETE") == 2 and "FAIL" not in by_number.values(), by_number


def test_two_tuners_starting_together_on_a_new_store_both_complete(tmp_path):
    """The fast twin of the slow storage-creation race (three attempts there): two tuners of
    different studies started at once on a store that has no studies.db yet."""
    store = tmp_path / "s"
    procs = [_popen(store, f"tune.name=n{i}", "tune.trials=1") for i in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1].decode()[-2000:] for o in outs]
    assert all(len(_study(store, f"n{i}")) == 1 for i in range(2))


@pytest.mark.slow   # a stress test of tens of seconds: python -m pytest -m slow
def test_two_tuners_of_one_study_leave_each_others_trials_alone(tmp_path):
    # issue 24: the second marked the first's live trial failed, and the first crashed
    store = tmp_path / "s"
    long = ["tune.name=both", "tune.trials=4", "tune.heartbeat=1", "horizon=30"]      # about 1 s a run
    first = _popen(store, *long)
    deadline = time.time() + 120
    while time.time() < deadline and not list((store / "trajectories").glob("*.parquet")):
        time.sleep(0.05)                                   # the first's trial 0 is running
    second = _popen(store, *long)
    outs = [p.communicate(timeout=300) for p in (first, second)]
    assert first.returncode == 0 and second.returncode == 0, [o[1].decode()[-2000:] for o in outs]
    s = optuna.load_study(study_name="both", storage=f"sqlite:///{store / 'tune' / TuneFiles.STUDIES_DB}")
    states = [t.state.name for t in s.trials]
    assert "FAIL" not in states and "RUNNING" not in states and states.count("COMPLETE") >= 4, states
    spans = sorted((t.datetime_start, t.datetime_complete) for t in s.trials)
    assert any(b[0] < a[1] for a, b in zip(spans, spans[1:])), spans           # the two ran trials at once
    assert all(math.isfinite(v) for t in s.trials for v in t.values)          # a shared point waited, never failed


@pytest.mark.slow   # a stress test of tens of seconds: python -m pytest -m slow
def test_tuners_starting_together_on_a_new_store_create_its_storage_once(tmp_path):
    # issue 24: two tuners of different studies raced on creating the SQLite schema (IntegrityError)
    for attempt in range(3):
        store = tmp_path / f"s{attempt}"
        procs = [_popen(store, f"tune.name=n{i}", "tune.trials=1") for i in range(2)]
        outs = [p.communicate(timeout=300) for p in procs]
        assert all(p.returncode == 0 for p in procs), [o[1].decode()[-2000:] for o in outs]
        for i in range(2):
            assert len(_study(store, f"n{i}")) == 1


@pytest.mark.parametrize("damage", ["garbage", "directory", "tune_is_a_file"])
def test_a_broken_study_database_is_one_line(tmp_path, damage):
    store = tmp_path / "s"
    _tune(store, "tune.trials=1")
    db = store / "tune" / TuneFiles.STUDIES_DB
    if damage == "garbage":
        db.write_bytes(b"this is not sqlite" * 100)
    elif damage == "directory":
        db.unlink()
        db.mkdir()
    else:
        import shutil
        shutil.rmtree(store / "tune")
        (store / "tune").write_text("a file\n")
    r = R.invoke(app, ["tune", *TINY, *SEARCH, "tune.name=t", "tune.trials=2", "--store", str(store), "-q"])
    assert r.exit_code == 2 and r.output.startswith("error: --store: ") and r.output.count("\n") == 1, r.output


def test_a_trial_that_raises_is_told_failed_not_left_running(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise UserError("an input file changed while tuning: x", "network.init_file")
    monkeypatch.setattr(tn, "evaluate", boom)
    r = R.invoke(app, ["tune", *TINY, *SEARCH, "tune.name=t", "tune.trials=2", "--store", str(tmp_path / "s"), "-q"])
    assert r.exit_code == 2 and "an input file changed" in r.output, r.output
    s = optuna.load_study(study_name="t", storage=f"sqlite:///{tmp_path / 's' / 'tune' / TuneFiles.STUDIES_DB}")
    assert [t.state.name for t in s.trials] == ["FAIL"]
    assert "an input file changed" in s.trials[0].user_attrs["error"]


def test_a_study_merges_its_trials_parts(tmp_path):
    # issue 24: every trial added a summary part (423 parts after 420 trials)
    store = tmp_path / "s"
    _tune(store, "tune.trials=5")
    for table in ("summary", "labels", "tags"):
        assert len(Store(store).parts(table)) == 1, table
        assert len(list((store / table).glob("part-*"))) == 1, table
    assert len(Store(store).summary()) == 10 and len(set(Store(store).runs()["variant"])) == 5
    assert R.invoke(app, ["verify", "--store", str(store)]).exit_code == 0
