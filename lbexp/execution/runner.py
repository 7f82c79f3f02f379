"""Configs -> jobs -> executor (serial, process pool, Dask) -> records -> store: `sweep`.

Every command that runs simulations (run, run --multirun, converge) calls sweep(). The parent
composes every config, records the grid's labels, claims each run before submitting it, and is
the only writer; workers get plain data (run_id, config, input digests) and return records. At
most 2 x workers jobs are in flight, and records are written as they arrive, so memory stays
flat however long the sweep.
"""

import contextlib
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field

from ..config import cost
from ..errors import UserError
from ..record.columns import summary_row, summary_table
from ..record.identity import digests as file_digests
from ..record.identity import physics, run_id
from .job import execute_batch
from .simulate import lanes, prepare

# One thread per run: parallelism is across runs. Set before any worker starts.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS",
               "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
FLUSH_ROWS, FLUSH_SECONDS = 64, 2.0


def single_threaded_env():
    for v in THREAD_VARS:
        os.environ[v] = "1"


@dataclass
class Tally:
    total: int = 0
    done: int = 0
    skipped: int = 0
    diverged: int = 0
    failed: int = 0
    busy: int = 0        # being run, or stored meanwhile, by another sweep on the same store
    started: float = field(default_factory=time.perf_counter)
    failures: list = field(default_factory=list)
    refused: list = field(default_factory=list)    # (run_id, message): an input file changed; not stored
    run_ids: list = field(default_factory=list)    # of every config, in grid order

    def line(self):
        n = self.done + self.diverged + self.failed
        todo = self.total - self.skipped - self.busy
        el = time.perf_counter() - self.started
        eta = el / n * (todo - n) if n else math.nan
        eta_s = "--" if math.isnan(eta) else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        return (f"[{n + self.skipped + self.busy}/{self.total}] done {self.done}  skipped {self.skipped + self.busy}  "
                f"diverged {self.diverged}  failed {self.failed}  ETA {eta_s}")


class Progress:
    """The sweep's progress: on a terminal a rich progress bar with the tally and the ETA, redrawn in
    place; elsewhere (a log file, CI) the tally as one line every 5 s and at the end."""

    def __init__(self, tally, stream=None, quiet=False):
        self.t, self.stream, self.quiet = tally, stream or sys.stderr, quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last, self.bar = 0.0, None

    def _start(self):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
        from rich.progress import Progress as Bar
        self.bar = Bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       TextColumn("ETA"), TimeRemainingColumn(), console=Console(file=self.stream, force_terminal=True),
                       auto_refresh=False)
        self.task = self.bar.add_task("", total=self.t.total)
        self.bar.start()

    def update(self, final=False):
        if self.quiet:
            return
        t = self.t
        if self.tty:
            if self.bar is None:
                self._start()
            # runs skipped as stored count as progress, but not into the rate the ETA is taken from
            self.bar.update(self.task, completed=t.done + t.diverged + t.failed + t.skipped + t.busy,
                            description=f"done {t.done}  skipped {t.skipped + t.busy}  diverged {t.diverged}  "
                                        f"failed {t.failed}", refresh=True)
            if final:
                self.bar.stop()
            return
        now = time.perf_counter()
        if final or now - self.last > 5.0:
            self.stream.write(t.line() + "\n")
            self.last = now


@dataclass
class Options:
    """How a sweep runs (none of it enters a run_id)."""
    executor: str = "process"
    workers: int = 2
    address: str = None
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
        r = cfg["runner"]
        return cls(**{"executor": r["executor"], "workers": r["workers"], "address": r["address"], **flags})


def jobs(cfgs):
    """[(run_id, cfg, digests)] for configs in grid order; the input files are read once per
    distinct set of files, not once per seed."""
    out, cache = [], {}
    for cfg in cfgs:
        key = (cfg["network"]["init_file"], cfg["plant"]["name"], cfg["plant"]["target"],
               tuple(cfg["plant"]["depends"]))
        if key not in cache:
            cache[key] = file_digests(cfg)
        out.append((run_id(cfg, cache[key]), cfg, cache[key]))
    return out


def plan(store, cfgs, force=False, rerun_failed=False, preflight=True):
    """(jobs to run, tally, labels): drop runs already stored unless forced; labels are the
    memberships (run_id, study, variant) of every config, stored or not. Checks theta_hat(0) in
    the parent."""
    finished, failed = store.finished_ids(), set(store.failures())
    all_jobs = jobs(cfgs)
    tally, todo, seen = Tally(total=len(cfgs)), [], set()
    labels = sorted({(rid, cfg["study"], cfg["variant"]) for rid, cfg, _ in all_jobs})
    for rid, cfg, dg in all_jobs:
        tally.run_ids.append(rid)
        if rid in seen:            # the same config twice in one grid
            tally.skipped += 1
            continue
        seen.add(rid)
        if not force and (rid in finished or (rid in failed and not rerun_failed)):
            tally.skipped += 1
            continue
        if preflight and cfg["projection"]["theta_bar"] is not None:
            prepare(cfg)           # raises UserError on theta_hat(0) outside the ball
        todo.append((rid, cfg, dg))
    return todo, tally, labels


def batches(todo, alone=False):
    """The jobs of `todo` in batches: the seeds of one grid point, B = simulate.lanes(cfg) at a
    time, in order of first appearance. A grid point's last seeds that do not fill a batch run
    one by one: a batch costs about as much as its B lanes whether they are full or not
    (benchmarks/results), so a part-filled one would be slower than its seeds run singly.
    alone: every job its own batch (--fail-fast, which must stop at the first failing run)."""
    if alone:
        return [[job] for job in todo]
    import json
    groups = {}
    for job in todo:
        cfg = {**physics(job[1]), "solver": job[1]["solver"], "seed": None}     # solver.batch included
        key = json.dumps(cfg, sort_keys=True, default=str) + json.dumps(job[2], sort_keys=True)
        groups.setdefault(key, []).append(job)
    out = []
    for group in groups.values():
        B = lanes(group[0][1])
        full = len(group) - len(group) % B if B > 1 else 0
        out += [group[i:i + B] for i in range(0, full, B)] + [[job] for job in group[full:]]
    return out


def sweep(cfgs, store, options=None):
    """Run every config of `cfgs` not yet in `store` and record the labels of all: the one path
    by which lbexp runs simulations. Returns the Tally (run_ids in grid order)."""
    o = options or Options()
    todo, tally, labels = plan(store, cfgs, force=o.force, rerun_failed=o.rerun_failed)
    from ..config.validate import plant_of
    cost.check_time([cfg for _, cfg, _ in todo], lambda c: plant_of(c).n, cfgs[0]["runner"] if cfgs else {}, o.yes)
    tags = [(rid, k, v) for rid in dict.fromkeys(tally.run_ids) for k, v in o.tags]
    return run(store, todo, tally, o, labels, tags, Progress(tally, quiet=o.quiet))


def _mp_context():
    """Workers forked from a fork server that has imported lbexp.worker, where there is one.

    Spawned workers each start an interpreter, re-run the parent's main script and import
    numba and lbexp, and numba sets itself up on their first run: seconds before a worker's
    first result, at every sweep. The fork server does that once (and prestart starts it while
    the parent composes the grid); its workers are forks of that single-threaded process, whose
    numba and LLVM state is safe to fork. It exists on Linux and macOS; elsewhere workers spawn.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["lbexp.execution.worker"])
        return ctx
    return multiprocessing.get_context("spawn")


def prestart(overrides=()):
    """Start the process pool's fork server now, in the background (a no-op without one).

    Called before the grid is composed: the server's imports then overlap the composition. The
    thread limits are set first, since the server's environment is every worker's. Skipped when
    the overrides choose another executor (a config file that does so still gets a server,
    which costs a second of one core and nothing else).
    """
    if any(o.replace(" ", "") in ("runner=dask", "runner.executor=dask", "runner.executor=serial")
           for o in overrides):
        return
    ctx = _mp_context()
    if ctx.get_start_method() == "forkserver":
        single_threaded_env()
        from multiprocessing import forkserver
        forkserver.ensure_running()


def _executor(kind, workers, address):
    if kind == "serial":
        return None, None
    single_threaded_env()
    if kind == "process":
        from .worker import init_worker
        return ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=init_worker,
                                   initargs=(os.getpid(),)), None
    from dask.distributed import Client, LocalCluster
    if address:
        try:
            client = Client(address)
        except (OSError, TimeoutError) as exc:
            raise UserError(f"cannot reach a Dask scheduler at {address} ({str(exc).splitlines()[0]})",
                            "runner.address") from None
        return client, None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def run(store, todo, tally, options=None, labels=(), tags=(), progress=None):
    """Run `todo` [(run_id, cfg, digests)], writing each record as it arrives; `labels` and `tags`
    are written first. Returns the tally."""
    o = options or Options()
    force, rerun_failed, fail_fast = o.force, o.rerun_failed, o.fail_fast
    rows, claimed_rows, last_flush = [], [], time.perf_counter()
    finished = store.finished_ids() if force else {}
    progress = progress or Progress(tally, quiet=True)
    held = set()        # claimed by this sweep and not yet released (committed, failed or given up)

    def release(rids):
        store.release(rids)
        held.difference_update(rids)

    def flush():
        nonlocal rows, claimed_rows, last_flush
        with deferred_signals():     # the part and the bookkeeping that says it is written, together
            if rows:
                with store.writing():
                    if force:
                        store.delete_rows([rid for rid in claimed_rows if rid in finished])
                    store.write_summary(rows)
                    release(claimed_rows)
            rows, claimed_rows, last_flush = [], [], time.perf_counter()

    def handle(rec):
        st = rec["status"]
        if st == "refused":          # an input file changed since composition: nothing is stored
            with store.writing():
                release([rec["run_id"]])
            tally.refused.append((rec["run_id"], rec["error"]))
        elif st == "failed":
            with deferred_signals(), store.writing():
                store.write_failure(rec)
                release([rec["run_id"]])
            tally.failed += 1
            tally.failures.append((rec["run_id"], rec["error"]))
        else:
            # converted now, so that a row the schema cannot hold fails before any file is written
            row = summary_table([summary_row(rec, o.command)])
            # a run's files and its pending row, together: a signal between them would leave files
            # no row names (an orphan) or a row naming no file
            with deferred_signals():
                with store.writing():
                    store.write_run_files(rec)
                rows.append(row)
                claimed_rows.append(rec["run_id"])
            if st == "diverged":
                tally.diverged += 1
            else:
                tally.done += 1
        if len(rows) >= FLUSH_ROWS or time.perf_counter() - last_flush > FLUSH_SECONDS:
            flush()
        progress.update()
        return st in ("failed", "refused") and fail_fast

    def take(rid):
        """Claim `rid` for this process, unless another sweep runs it or has stored it since planning."""
        with store.writing():
            if not store.claim(rid):
                tally.busy += 1
                return False
            held.add(rid)
            if not force and store.done(rid, count_failed=not rerun_failed):
                release([rid])
                tally.busy += 1
                return False
        return True

    executor = o.executor
    pool, cluster = _executor(executor, o.workers, o.address)   # before the store is touched: a scheduler
    # batches are claimed seed by seed as they are drawn: one another sweep took loses that seed only
    queue = (b for b in ([job for job in batch if take(job[0])] for batch in batches(todo, fail_fast)) if b)
    ok = False
    try:
        store.open_for_writing()
        with store.writing():
            store.add_labels(labels)
            store.add_tags(tags)
        if pool is None:
            for batch in queue:
                if any([handle(rec) for rec in execute_batch(batch)]):
                    break
        else:
            _drive(pool, executor, queue, handle, 2 * o.workers, release)
        ok = True
    except KeyboardInterrupt:
        _interrupt(pool, executor)
        raise
    finally:
        try:
            flush()
        except UserError:
            if ok:              # else the store failed already, and that first error is the one to report
                raise
        finally:
            _close(pool, cluster, executor)
            if held:            # stopped by an error: what this sweep still claims is free again
                try:
                    release(list(held))
                except OSError:
                    pass        # the store is what failed; the claims go stale when this process exits
            progress.update(final=True)
    return tally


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


def _interrupt(pool, executor):
    """Stop the runs the pool's workers are computing: a compiled loop returns to Python only
    when told (kernel.simulate polls a flag that SIGINT sets), and a worker has not seen a
    SIGTERM sent to the sweep alone. The unfinished runs store nothing."""
    if pool is None or executor != "process":
        return
    for proc in list(getattr(pool, "_processes", {}).values()):
        try:
            os.kill(proc.pid, signal.SIGINT)
        except (OSError, AttributeError):
            pass


def _close(pool, cluster, executor):
    if pool is not None:
        if executor == "process":
            pool.shutdown(wait=True, cancel_futures=True)
        else:
            pool.close()
    if cluster is not None:
        cluster.close()


def _drive(pool, kind, queue, handle, window, release):
    """Keep `window` jobs of `queue` (claimed as drawn) in flight; on fail-fast start nothing new,
    cancel and release what is queued, and record what is already running."""
    pending, stop = {}, False

    def submit_next():
        for batch in queue:
            fut = pool.submit(execute_batch, batch, pure=False) if kind == "dask" else pool.submit(execute_batch, batch)
            pending[fut] = [job[0] for job in batch]
            return True
        return False

    while len(pending) < window and submit_next():
        pass
    while pending:
        if kind == "dask":
            from dask.distributed import wait as dwait
            done = dwait(list(pending), return_when="FIRST_COMPLETED").done
        else:
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for fut in done:
            pending.pop(fut)
            stop = any([handle(rec) for rec in fut.result()]) or stop
        if stop:
            # Nothing new starts. Queued jobs are cancelled and released; a job a worker has
            # already started cannot be (the pool waits for it on shutdown), so its record is
            # kept rather than its work thrown away.
            # (dask's cancel also drops a running task's result, and returns nothing)
            running = []
            for fut, rids in pending.items():
                if kind == "dask":
                    fut.cancel()
                elif not fut.cancel():
                    running.append(fut)
                    continue
                release(rids)
            pending.clear()
            for fut in running:
                for rec in fut.result():
                    handle(rec)
            break
        while len(pending) < window and submit_next():
            pass
