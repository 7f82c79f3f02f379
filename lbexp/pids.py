"""Whether a process of this host still runs: the question behind stale claims and temporaries
(store.py) and behind a pool worker watching its sweep (worker.py)."""

import os


def alive(pid):
    """The kernel's answer: True while `pid` exists, a zombie (exited, not yet reaped) included,
    and for a process of another user (it may hold a claim on a shared store)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def zombie(pid):
    """True if `pid` has exited and waits for its parent to reap it; False where /proc cannot say
    (macOS)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return False
