"""Where a sweep's jobs run, behind one interface: in this process (Serial), in a process pool
whose workers fork from a warm fork server (Pool), or on a Dask cluster (Dask).

Each has submit(batch) -> a future of the batch's records, wait(futures) -> those done (at least
one), cancel(future) -> whether it was stopped before it started, interrupt() (stop the runs in
progress: a Ctrl-C of the sweep), close(), and `window`, how many jobs to keep in flight.
"""

import multiprocessing
import os
import signal
import threading
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

from ..config.schema import allowed_of
from ..errors import UserError
from .job import execute_batch

# One thread per run: parallelism is across runs. Set before any worker starts.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS",
               "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
# seconds a worker has to stop its run after an interrupt: the compiled loop polls its halt flag
# every 1024 steps (milliseconds), so a worker still busy after this is inside code that never
# polls it (a user plant's f that never returns), and is killed
GRACE_S = 2.0


def single_threaded_env():
    for v in THREAD_VARS:
        os.environ[v] = "1"


def mp_context():
    """Workers forked from a fork server that has imported lbexp.execution.worker, where there is one.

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
    ctx = mp_context()
    if ctx.get_start_method() == "forkserver":
        single_threaded_env()
        from multiprocessing import forkserver
        forkserver.ensure_running()


class Serial:
    """Each batch computed in this process when it is submitted: one in flight, so that a failure
    with --fail-fast stops the sweep before the next run starts."""
    window = 1

    def submit(self, batch):
        fut = Future()
        fut.set_result(execute_batch(batch))
        return fut

    def wait(self, futures):
        return set(futures)

    def cancel(self, fut):
        return True

    def interrupt(self):
        pass

    def close(self):
        pass


class Pool:
    """A process pool of `workers`; each worker reports its pid, so that a Ctrl-C of the sweep can
    stop their runs (a compiled loop returns to Python only when told, and a worker does not see
    a SIGTERM sent to the sweep alone)."""

    def __init__(self, workers):
        from .worker import init_worker
        single_threaded_env()
        ctx = mp_context()
        self._pids, self._seen, self._interrupted = ctx.SimpleQueue(), set(), False
        self.window = 2 * workers
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=init_worker,
                                        initargs=(os.getpid(), self._pids))

    def submit(self, batch):
        return self.pool.submit(execute_batch, batch)

    def wait(self, futures):
        return wait(list(futures), return_when=FIRST_COMPLETED)[0]

    def cancel(self, fut):
        return fut.cancel()

    def interrupt(self):
        self._interrupted = True
        self._signal(signal.SIGINT)

    def _signal(self, sig):
        while not self._pids.empty():
            self._seen.add(self._pids.get())
        for pid in self._seen:
            try:
                os.kill(pid, sig)
            except OSError:
                pass

    def close(self):
        """Shut the pool down; after an interrupt, a worker not stopped within GRACE_S is killed
        (the sweep then releases the claims of its runs, which store nothing)."""
        if not self._interrupted:
            self.pool.shutdown(wait=True, cancel_futures=True)
            return
        done = threading.Thread(target=self.pool.shutdown, kwargs=dict(wait=True, cancel_futures=True), daemon=True)
        done.start()
        done.join(GRACE_S)
        if done.is_alive():
            self._signal(signal.SIGKILL)
            done.join()


class Dask:
    """A Dask client: of a local cluster of `workers` processes, or of the scheduler at `address`.
    A task already inside the loop runs to its end (its worker is not signalled)."""

    def __init__(self, workers, address):
        from dask.distributed import Client, LocalCluster
        single_threaded_env()
        self.window, self.cluster = 2 * workers, None
        if address:
            try:
                self.client = Client(address)
            except (OSError, TimeoutError) as exc:
                raise UserError(f"cannot reach a Dask scheduler at {address} ({str(exc).splitlines()[0]})",
                                "runner.address") from None
        else:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None)
            self.client = Client(self.cluster)

    def submit(self, batch):
        return self.client.submit(execute_batch, batch, pure=False)

    def wait(self, futures):
        from dask.distributed import wait as dwait
        return dwait(list(futures), return_when="FIRST_COMPLETED").done

    def cancel(self, fut):
        fut.cancel()            # dask's cancel drops a running task's result too, and returns nothing
        return True

    def interrupt(self):
        pass

    def close(self):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def executor(kind, workers, address):
    """The executor runner.executor names (one of the values its schema field allows)."""
    if kind not in allowed_of("runner.executor"):
        raise ValueError(f"runner.executor {kind!r} is none of {allowed_of('runner.executor')} (config.validate checks it first)")
    if kind == "serial":
        return Serial()
    if kind == "process":
        return Pool(workers)
    return Dask(workers, address)


def drive(ex, queue, handle, release):
    """Keep ex.window jobs of `queue` (claimed as drawn) in flight, handing each record to
    `handle`; when handle says stop (fail-fast), start nothing new, cancel and release what is
    queued, and record what is already running."""
    pending, stop = {}, False

    def submit_next():
        for batch in queue:
            pending[ex.submit(batch)] = [job.run_id for job in batch]
            return True
        return False

    while len(pending) < ex.window and submit_next():
        pass
    while pending:
        for fut in ex.wait(pending):
            pending.pop(fut)
            stop = any([handle(rec) for rec in fut.result()]) or stop
        if stop:
            # Nothing new starts. Queued jobs are cancelled and released; a job a worker has
            # already started cannot be (the pool waits for it on shutdown), so its record is
            # kept rather than its work thrown away.
            running = []
            for fut, rids in pending.items():
                if ex.cancel(fut):
                    release(rids)
                else:
                    running.append(fut)
            pending.clear()
            for fut in running:
                for rec in fut.result():
                    handle(rec)
            break
        while len(pending) < ex.window and submit_next():
            pass
