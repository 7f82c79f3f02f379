"""Configs -> jobs -> executor (executors.py: serial, process pool, Dask) -> records -> store: `sweep`.

Every command that runs simulations (run, run --multirun, converge, tune) calls sweep(). The parent
composes every config, records the grid's labels, claims each run before submitting it, and is
the only writer; workers get plain data (run_id, config, input digests) and return records. At
most the executor's window of jobs is in flight, and records are written as they arrive, so
memory stays flat however long the sweep, but for the status and metrics of each run the tally
keeps for the caller (Tally.results).
"""

import contextlib
import signal
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, fields

from ..config import cost
from ..config.plant import plant_resolver
from ..config.resolved import plain
from ..config.schema import RunnerConfig
from ..errors import UserError
from ..record.columns import METRICS, summary_row, summary_table
from ..record.identity import digests as file_digests
from ..record.identity import files_named, physics, run_id
from ..status import Status
from .executors import drive, executor
from .job import Batch, Job
from .progress import Counts, Progress
from .simulate import lanes, prepare

FLUSH_ROWS, FLUSH_SECONDS = 64, 2.0


# the runner.* keys a sweep's Options carry, with the schema's defaults (never a second copy of them)
FROM_RUNNER = ("executor", "workers", "address")
_RUNNER = {f.name: f.default for f in fields(RunnerConfig) if f.name in FROM_RUNNER}


@dataclass(frozen=True)
class Options:
    """How a sweep runs (none of it enters a run_id)."""
    executor: str = _RUNNER["executor"]
    workers: int = _RUNNER["workers"]
    address: str = _RUNNER["address"]
    fail_fast: bool = False
    force: bool = False
    rerun_failed: bool = False
    yes: bool = False             # run beyond runner.max_steps / runner.max_sweep_steps
    tags: tuple = ()              # (key, value) recorded for every run of the grid
    command: str = ""             # the command line, recorded with each run
    quiet: bool = True            # no progress line

    @classmethod
    def from_config(cls, cfg, **flags):
        """The options a config's runner.* group chooses, with the command's flags on top."""
        return cls(**{**{k: getattr(cfg.runner, k) for k in FROM_RUNNER}, **flags})


def jobs(cfgs):
    """[(run_id, cfg, digests)] for configs in grid order; the input files are read once per
    distinct set of files, not once per seed."""
    out, cache = [], {}
    for cfg in cfgs:
        key = files_named(cfg)
        if key not in cache:
            cache[key] = file_digests(cfg)
        out.append(Job(run_id(cfg, cache[key]), cfg, cache[key]))
    return out


def plan(store, cfgs, force=False, rerun_failed=False, preflight=True, plant=None):
    """(jobs to run, Counts, labels): drop runs already stored unless forced; labels are the
    memberships (run_id, study, variant) of every config, stored or not. Checks theta_hat(0) in
    the parent; `plant` resolves a config's Plant (config.plant.plant_resolver, one of its own if None)."""
    plant = plant or plant_resolver()
    finished, failed = store.finished_ids(), set(store.failures())
    all_jobs = jobs(cfgs)
    tally, todo, seen = Counts(total=len(cfgs)), [], set()
    labels = sorted({(job.run_id, job.cfg.study, job.cfg.variant) for job in all_jobs})
    for job in all_jobs:
        rid, cfg = job.run_id, job.cfg
        tally.run_ids.append(rid)
        if rid in seen:            # the same config twice in one grid
            tally.skipped += 1
            continue
        seen.add(rid)
        if not force and (rid in finished or (rid in failed and not rerun_failed)):
            tally.skipped += 1
            continue
        if preflight and cfg.projection.theta_bar is not None:
            prepare(cfg, plant=plant(cfg))     # raises UserError on theta_hat(0) outside the ball
        todo.append(job)
    return todo, tally, labels


def batches(todo, alone=False):
    """The jobs of `todo` in batches: the seeds of one grid point, B = simulate.lanes(cfg) at a
    time, in order of first appearance. A grid point's last seeds that do not fill a batch run in a
    part-filled one (its idle lanes repeat a seed, their results dropped): dearer per seed than
    alone, but it spares the sweep a second compilation, of the single-seed loop (about 10 s,
    more than the idle lanes cost; benchmarks/results). A grid point of one seed runs alone.
    alone: every job its own batch (--fail-fast, which must stop at the first failing run)."""
    if alone:
        return [[job] for job in todo]
    import json
    groups = {}
    for job in todo:
        cfg = {**physics(job.cfg), "solver": plain(job.cfg.solver), "seed": None}     # solver.batch included
        key = json.dumps(cfg, sort_keys=True, default=str) + json.dumps(job.digests, sort_keys=True)
        groups.setdefault(key, []).append(job)
    out = []
    for group in groups.values():
        B = lanes(group[0].cfg) if len(group) > 1 else 1
        out += [Batch(group[i:i + B]) if B > 1 else group[i:i + B] for i in range(0, len(group), B)]
    return out


def sweep(cfgs, store, options=None):
    """Run every config of `cfgs` not yet in `store` and record the labels of all: the one path
    by which lbexp runs simulations. Returns the Tally (run_ids in grid order)."""
    o = options or Options()
    plant = plant_resolver()
    todo, tally, labels = plan(store, cfgs, force=o.force, rerun_failed=o.rerun_failed, plant=plant)
    cost.check_time([job.cfg for job in todo], plant, cfgs[0].runner if cfgs else None, o.yes)
    tags = [(rid, k, v) for rid in dict.fromkeys(tally.run_ids) for k, v in o.tags]
    return run_jobs(store, todo, tally, o, labels, tags, Progress(tally, quiet=o.quiet))


def run_jobs(store, todo, tally, options=None, labels=(), tags=(), progress=None):
    """Run `todo` [Job], counting into `tally` (Counts) and writing each record as it arrives;
    `labels` and `tags` are written first. Returns the Tally, frozen."""
    o = options or Options()
    w = Writer(store, tally, o, progress or Progress(tally, quiet=True))
    ex = executor(o.executor, o.workers, o.address)   # before the store is touched: a scheduler
    # batches are claimed seed by seed as they are drawn: one another sweep took loses that seed only
    queue = (b for b in (type(batch)(job for job in batch if w.take(job.run_id)) for batch in batches(todo, o.fail_fast))
             if b)
    ok = False
    try:
        store.open_for_writing()
        with store.writing():
            store.add_labels(labels)
            store.add_tags(tags)
        drive(ex, queue, w.handle, w.release)
        ok = True
    except KeyboardInterrupt:
        ex.interrupt()
        raise
    except BrokenProcessPool:
        # a worker died outright (a signal: a crash in compiled code, the out-of-memory killer); its
        # runs store nothing and every claim of this sweep is released below
        ok = True       # what was written whole is committed on the way out
        raise UserError("a worker process died while running (killed by a signal: a crash in compiled code, "
                        "such as a plant writing past its arrays, or the out-of-memory killer); its runs stored "
                        "nothing; run one of them with runner.executor=serial to see the crash",
                        "runner.executor") from None
    finally:
        try:
            w.flush()
        except UserError:
            if ok:              # else the store failed already, and that first error is the one to report
                raise
        finally:
            ex.close()
            w.release_held()
            w.progress.update(final=True)
    return tally.freeze()


class Writer:
    """The parent's side of a sweep: claims runs, writes each record as it arrives (a run's files
    at once, its summary row in a part of up to FLUSH_ROWS rows or FLUSH_SECONDS), keeps the tally."""

    def __init__(self, store, tally, options, progress):
        self.store, self.tally, self.o, self.progress = store, tally, options, progress
        self.rows, self.claimed_rows, self.last_flush = [], [], time.perf_counter()
        self.finished = store.finished_ids() if options.force else {}
        self.held = set()   # claimed by this sweep and not yet released (committed, failed or given up)

    def release(self, rids):
        self.store.claims.release(rids)
        self.held.difference_update(rids)

    def release_held(self):
        """Stopped by an error: what this sweep still claims is free again."""
        if self.held:
            try:
                self.release(list(self.held))
            except OSError:
                pass        # the store is what failed; the claims go stale when this process exits

    def take(self, rid):
        """Claim `rid` for this process, unless another sweep runs it or has stored it since planning."""
        store = self.store
        with store.writing():
            if not store.claims.claim(rid):
                self.tally.busy += 1
                return False
            self.held.add(rid)
            if not self.o.force and store.done(rid, count_failed=not self.o.rerun_failed):
                self.release([rid])
                self.tally.busy += 1
                return False
        return True

    def flush(self):
        store = self.store
        with deferred_signals():     # the part and the bookkeeping that says it is written, together
            if self.rows:
                with store.writing():
                    if self.o.force:
                        store.delete_rows([rid for rid in self.claimed_rows if rid in self.finished])
                    store.write_summary(self.rows)
                    self.release(self.claimed_rows)
            self.rows, self.claimed_rows, self.last_flush = [], [], time.perf_counter()

    def handle(self, rec):
        """Record one result; True if the sweep should stop (a failure with --fail-fast)."""
        store, tally, st = self.store, self.tally, rec.status
        if st == Status.REFUSED:          # an input file changed since composition: nothing is stored
            with store.writing():
                self.release([rec.run_id])
            tally.refused.append((rec.run_id, rec.error))
        elif st == Status.FAILED:
            with deferred_signals(), store.writing():
                store.write_failure(rec)
                self.release([rec.run_id])
            tally.failed += 1
            tally.failures.append((rec.run_id, rec.error))
        else:
            # converted now, so that a row the schema cannot hold fails before any file is written
            files = store.encode_run_files(rec)
            fields = summary_row(rec, self.o.command, files.digests)
            row = summary_table([fields])
            # a run's files and its pending row, together: a signal between them would leave files
            # no row names (an orphan) or a row naming no file
            with deferred_signals():
                with store.writing():
                    store.write_run_files(files)
                self.rows.append(row)
                self.claimed_rows.append(rec.run_id)
            # the status and metrics only (a few hundred bytes), not the row's config and provenance
            tally.rows[rec.run_id] = {k: fields[k] for k in ("status", *METRICS)}
            if st == Status.DIVERGED:
                tally.diverged += 1
            else:
                tally.done += 1
        if len(self.rows) >= FLUSH_ROWS or time.perf_counter() - self.last_flush > FLUSH_SECONDS:
            self.flush()
        self.progress.update()
        return st in (Status.FAILED, Status.REFUSED) and self.o.fail_fast


@contextlib.contextmanager
def deferred_signals():
    """Hold SIGINT and SIGTERM until the block is done, then deliver them to the handlers that
    were in place: for writes that the store must see whole or not at all. (Blocking the signals
    with pthread_sigmask would not do: the pool's threads do not block them, and Python runs its
    handler in the main thread whichever thread the kernel chose.) A no-op off the main thread,
    where handlers cannot be set."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = []
    signals = (signal.SIGINT, signal.SIGTERM)
    before = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in signals}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
        if held:
            signal.raise_signal(held[0])
