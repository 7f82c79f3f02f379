"""The studies database of lbexp tune: Optuna's RDB storage on SQLite in the store
(TuneFiles.studies_db), heartbeats, stale trials and what a finished trial's error reads.

The storage is opened and a study created under LOCK, so tuners starting together do not race
on the schema. A running trial beats every tune.heartbeat seconds (Heartbeat); one whose last
beat is older than HEARTBEAT_GRACE intervals belongs to a tuner that died, and fail_stale marks
it failed, while a live tuner's trial is left alone.

The one module that reaches into Optuna: a heartbeat needs the study's storage and the trial's
id, which Optuna keeps private (`_storage`, `_trial_id`); `_heartbeat_target` alone reads them.
"""

import warnings

from ..errors import UserError

LOCK = "tune/.lock"        # held while the storage is opened (its schema created) and a study created
HEARTBEAT_GRACE = 2        # heartbeat intervals without a beat after which a running trial is dead


def storage_url(store):
    return f"sqlite:///{store.tune.studies_db(create=True)}"


def _unreadable_db(store, exc):
    first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return UserError(f"{store.tune.studies_db()} is not a study database Optuna can read ({type(exc).__name__}: "
                     f"{first[:200]}); move it away and tune again", "--store")


def storage(store, t):
    """The studies' storage, with heartbeats every tune.heartbeat seconds; opened under LOCK."""
    import optuna
    import sqlalchemy.exc
    url = storage_url(store)
    with store.lock(LOCK), warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            return optuna.storages.RDBStorage(url, heartbeat_interval=int(t.heartbeat),
                                              grace_period=HEARTBEAT_GRACE * int(t.heartbeat))
        except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.OptunaError, RuntimeError, ValueError) as exc:
            raise _unreadable_db(store, exc) from None


def beat(study, trial):
    """One heartbeat for a trial just asked: Optuna never takes a trial without a beat for stale,
    so a tuner killed before its first beat would leave the trial running for good (the window
    left is the ask's transaction and this one)."""
    storage, trial_id = _heartbeat_target(study, trial)
    storage.record_heartbeat(trial_id)


def _heartbeat_target(study, trial):
    """(the study's storage, the trial's id): Optuna's private attributes, read here only."""
    return study._storage, trial._trial_id


class Heartbeat:
    """Beats for one running trial from a thread while the trial's runs are computed."""

    def __init__(self, study, trial):
        import threading
        self.storage, self.trial_id = _heartbeat_target(study, trial)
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


def open_study(store, name, t, sampler):
    import optuna
    import sqlalchemy.exc
    store.open_for_writing()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st = storage(store, t)
    try:
        with store.lock(LOCK):
            study = optuna.create_study(storage=st, study_name=name, load_if_exists=True,
                                        directions=["minimize"] * len(t.objectives), sampler=sampler)
    except sqlalchemy.exc.SQLAlchemyError as exc:
        raise _unreadable_db(store, exc) from None
    if len(study.directions) != len(t.objectives):
        raise UserError(f"study {name!r} exists with {len(study.directions)} objectives; name another (tune.name)",
                        "tune.objectives")
    fail_stale(study)
    return study


def trial_error(trial):
    """A finished trial's error: None if it completed. A failed trial whose error is None was
    killed while it reported, between clearing its error and telling its values (two writes no
    transaction joins), and was then failed as stale: it was interrupted."""
    if trial.state.name != "FAIL":
        return None
    return trial.user_attrs.get("error") or "interrupted"


# a running trial that never got its first beat and its "interrupted" mark (a tuner killed between its
# ask and its beat) is dead once it is this many heartbeat grace periods old: a live tuner marks it
# within milliseconds of asking
UNBEATEN_GRACES = 2


def fail_stale(study):
    """Fail the running trials whose heartbeat is stale (Optuna's fail_stale_trials, still marked
    experimental though unchanged since Optuna 2.9), and those a tuner killed before their first
    beat left: Optuna never takes a trial without a beat for stale, so one stayed RUNNING for good
    (the default suite's kill-and-resume twin caught it under load)."""
    import datetime

    import optuna
    from optuna.trial import TrialState
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)
    now = datetime.datetime.now()
    for tr in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if "error" in tr.user_attrs or tr.datetime_start is None:
            continue
        storage, trial_id = _heartbeat_target(study, tr)
        interval = storage.get_heartbeat_interval()
        if interval and (now - tr.datetime_start).total_seconds() > UNBEATEN_GRACES * HEARTBEAT_GRACE * interval:
            try:
                storage.set_trial_user_attr(trial_id, "error", "interrupted")
                study.tell(tr.number, state=TrialState.FAIL)
            except optuna.exceptions.UpdateFinishedTrialError:
                pass


def fail(study, trial, error):
    import optuna
    from optuna.trial import TrialState
    try:
        trial.set_user_attr("error", error[:500])
        study.tell(trial, state=TrialState.FAIL)
    except optuna.exceptions.UpdateFinishedTrialError:
        pass
