"""Jobs -> executor (serial, process pool, Dask) -> records -> store.

The parent composes every config, claims each run before submitting it, and is the only
writer; workers get plain dicts and return records. At most 2 x workers jobs are in flight, and
records are written as they arrive, so memory stays flat however long the sweep.
"""

import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field

from .errors import UserError
from .record import execute, static_provenance, summary_row
from .simulate import prepare, run_id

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

    def line(self):
        n = self.done + self.diverged + self.failed
        todo = self.total - self.skipped - self.busy
        el = time.perf_counter() - self.started
        eta = el / n * (todo - n) if n else math.nan
        eta_s = "--" if math.isnan(eta) else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        return (f"[{n + self.skipped + self.busy}/{self.total}] done {self.done}  skipped {self.skipped + self.busy}  "
                f"diverged {self.diverged}  failed {self.failed}  ETA {eta_s}")


class Progress:
    def __init__(self, tally, stream=None, quiet=False):
        self.t, self.stream, self.quiet = tally, stream or sys.stderr, quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last = 0.0

    def update(self, final=False):
        if self.quiet:
            return
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r" + self.t.line() + ("\n" if final else ""))
            self.stream.flush()
        elif final or now - self.last > 5.0:
            self.stream.write(self.t.line() + "\n")
            self.last = now


def plan(store, cfgs, force=False, rerun_failed=False, preflight=True):
    """(to run, tally): drop runs already stored unless forced. Checks theta_hat(0) in the parent."""
    finished, failed = store.finished_ids(), set(store.failures())
    tally, todo, seen = Tally(total=len(cfgs)), [], set()
    for cfg in cfgs:
        rid = run_id(cfg)
        if rid in seen:            # the same config twice in one grid
            tally.skipped += 1
            continue
        seen.add(rid)
        if not force and (rid in finished or (rid in failed and not rerun_failed)):
            tally.skipped += 1
            continue
        if preflight and cfg["projection"]["theta_bar"] is not None:
            prepare(cfg)           # raises UserError on theta_hat(0) outside the ball
        todo.append((rid, cfg))
    return todo, tally


def _mp_context():
    """Workers forked from a fork server that has imported lbexp.worker, where there is one.

    Spawned workers each start an interpreter, re-run the parent's main script and import
    numba and lbexp, and numba sets itself up on their first run: 1.5-3 s before a worker's
    first result, at every sweep. The fork server does that once (and prestart starts it while
    the parent composes the grid); its workers are forks of that single-threaded process, whose
    numba and LLVM state is safe to fork. It exists on Linux and macOS; elsewhere workers spawn.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["lbexp.worker"])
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
        from .worker import watch_parent
        return ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=watch_parent,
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


def run(store, todo, tally, executor="process", workers=2, address=None, fail_fast=False, force=False,
        rerun_failed=False, progress=None):
    """Run `todo` [(run_id, cfg)], writing each record as it arrives. Returns the tally."""
    prov = static_provenance()
    rows, claimed_rows, last_flush = [], [], time.perf_counter()
    finished = store.finished_ids() if force else {}
    progress = progress or Progress(tally, quiet=True)
    held = set()        # claimed by this sweep and not yet released (committed, failed or given up)

    def release(rids):
        store.release(rids)
        held.difference_update(rids)

    def flush():
        nonlocal rows, claimed_rows, last_flush
        if rows:
            with store.writing():
                if force:
                    store.delete_rows([r["run_id"] for r in rows if r["run_id"] in finished])
                store.write_summary(rows)
                release(claimed_rows)
        rows, claimed_rows, last_flush = [], [], time.perf_counter()

    def handle(rec):
        st = rec["status"]
        if st == "failed":
            with store.writing():
                store.write_failure(rec)
                release([rec["run_id"]])
            tally.failed += 1
            tally.failures.append((rec["run_id"], rec["error"]))
        else:
            with store.writing():
                store.write_run_files(rec)
            rows.append(summary_row(rec, prov))
            claimed_rows.append(rec["run_id"])
            if st == "diverged":
                tally.diverged += 1
            else:
                tally.done += 1
        if len(rows) >= FLUSH_ROWS or time.perf_counter() - last_flush > FLUSH_SECONDS:
            flush()
        progress.update()
        return st == "failed" and fail_fast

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

    pool, cluster = _executor(executor, workers, address)   # before the store is touched: a scheduler
    queue = (job for job in todo if take(job[0]))           # that cannot be reached writes nothing
    ok = False
    try:
        store.open_for_writing()
        if pool is None:
            for rid, cfg in queue:
                if handle(execute((rid, cfg))):
                    break
        else:
            _drive(pool, executor, queue, handle, 2 * workers, release)
        ok = True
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
        for rid, cfg in queue:
            fut = pool.submit(execute, (rid, cfg), pure=False) if kind == "dask" else pool.submit(execute, (rid, cfg))
            pending[fut] = rid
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
            rid = pending.pop(fut)
            stop = handle(fut.result()) or stop
        if stop:
            # Nothing new starts. Queued jobs are cancelled and released; a job a worker has
            # already started cannot be (the pool waits for it on shutdown), so its record is
            # kept rather than its work thrown away.
            # (dask's cancel also drops a running task's result, and returns nothing)
            running = []
            for fut, rid in pending.items():
                if kind == "dask":
                    fut.cancel()
                elif not fut.cancel():
                    running.append(fut)
                    continue
                release([rid])
            pending.clear()
            for fut in running:
                handle(fut.result())
            break
        while len(pending) < window and submit_next():
            pass
