"""Claims: a run in flight is a file claims/<run_id> holding pid@host, created with O_EXCL, so two
sweeps on one store never run one configuration twice. A claim still empty after CLAIM_WRITE_S, or
owned by a dead process of this host, is stale and removed under CLAIMS_LOCK."""

import os
import time

import psutil

from .files import HOST, TMP, read_text

CLAIMS_LOCK = ".lock-claims"   # held only while removing stale claims
CLAIM_WRITE_S = 60.0           # an unwritten claim older than this was left by a process that died

class Claims:
    def __init__(self, root, lock):
        self.dir, self.lock = root / "claims", lock

    def state(self, path):
        """'gone', 'stale' (its owner is a dead process of this host) or 'live'."""
        try:
            text = read_text(path)
            age = time.time() - path.stat().st_mtime
        except FileNotFoundError:
            return "gone"
        except OSError:
            return "live"
        pid, at, host = text.partition("@")
        if not at or not pid.isdigit():
            # created (O_EXCL) but its owner not yet written in: a claim in the making, unless
            # it has stayed so far longer than any owner takes to write a line
            return "stale" if age > CLAIM_WRITE_S else "live"
        # a zombie (exited, not reaped) still exists: its claims stay live until it is reaped
        return "stale" if host == HOST and not psutil.pid_exists(int(pid)) else "live"

    def remove_if_stale(self, path):
        """Remove a stale claim; True if `path` is now free.

        Only a stale claim is removed, and under a lock: a claim can be created only where none
        exists, so the stale file read here is still the one removed, unless a second remover
        removed it and a third process claimed the run meanwhile (the lock rules that out). A
        claim found gone is left to whoever creates it first (O_EXCL)."""
        with self.lock(CLAIMS_LOCK):
            state = self.state(path)
            if state == "stale":
                path.unlink(missing_ok=True)
            return state != "live"

    def _create(self, path):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return False
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}@{HOST}")
        return True

    def claim(self, rid):
        """True if this process now owns run `rid` (no other live process is running it)."""
        path = self.dir / rid
        return self._create(path) or (self.remove_if_stale(path) and self._create(path))

    def in_flight(self, rid):
        """Whether a live process holds the claim of run `rid` (it is being computed)."""
        return self.state(self.dir / rid) == "live"

    def release(self, rids):
        for rid in rids:
            (self.dir / rid).unlink(missing_ok=True)

    def clean(self):
        """Remove the stale claims (of processes of this host that no longer run)."""
        for p in self.dir.glob("*"):
            if not p.name.startswith(TMP):
                self.remove_if_stale(p)
