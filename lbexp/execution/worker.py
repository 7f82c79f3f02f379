"""Imported once by a sweep's fork server (executors.prestart), so that every worker forks warm.

A worker needs lbexp's simulation modules and numba, numba's compilation target, which numba
sets up on its first compiled call by importing its whole library and scipy.linalg, and the
reference's ufuncs: together seconds. Done here, each worker inherits them instead of paying
them at its first run (`python benchmarks/bench.py sweep` measures a sweep's start-up). Nothing here compiles a kernel: on an empty
cache that stays the workers' job, side by side under jitcache's locks.
"""

import os
import signal
import threading
import time

import numpy as np
import psutil

from ..core import activations
from ..core.compiled import host
from ..record import provenance
from .job import execute, execute_batch  # noqa: F401  the workers' entry points
from .simulate import simulate  # the numerical core, numba and numpy with it

__all__ = ["execute", "simulate", "init_worker"]

PARENT_POLL_S = 0.5


def gone(pid):
    """Whether process `pid` has exited, a zombie (exited, not yet reaped) included; a process we
    may not inspect (another user's) is taken as running."""
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True
    except psutil.AccessDenied:
        return False


def init_worker(pid, pids=None):
    """The pool's initializer: SIGINT and SIGTERM stop this worker's runs (host.request_halt:
    the run in progress stops within milliseconds and stores nothing, later ones do not start;
    a worker waiting for a job is not disturbed and exits when the pool shuts down), and the
    worker exits once the sweep's process `pid` is gone. Its own pid goes to the queue `pids`,
    by which the sweep signals its workers (executors.Pool.interrupt)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: host.request_halt())
    if pids is not None:
        pids.put(os.getpid())
    watch_parent(pid)


def watch_parent(pid):
    """The pool's initializer: exit this worker once the sweep's process `pid` is gone.

    Why: a worker waits for jobs on a queue whose writing end every worker holds too, and the
    fork server waits for its workers, so when the sweep is killed outright (SIGKILL, or a
    crash) neither ever sees an end: they would sleep forever, holding their memory. A thread
    that looks every half second costs nothing; while a simulation runs it waits for the GIL,
    so a worker notices between runs or while idle. A zombie sweep counts as gone: a
    launcher that reads its output before reaping it would otherwise wait for the workers forever.
    """
    def watch():
        while not gone(pid):
            time.sleep(PARENT_POLL_S)
        os._exit(1)
    threading.Thread(target=watch, name="lbexp-watch-parent", daemon=True).start()


provenance.static()         # git, the CPU: once in the fork server, not once per worker
activations.tanh(0.0)       # a first cached call: numba's target is set up, forks inherit it
activations.dact_np(0, np.zeros(1), activations.act_np(0, np.zeros(1)))   # builds both ufuncs
