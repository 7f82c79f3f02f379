"""Claims: however many sweeps share a store, each run is claimed by exactly one live process.

test_sweep's two concurrent sweeps once stored a run twice (2026-12-15): a claim is created
empty (O_EXCL) and its owner written after, and a second sweep reading it in between took the
empty file for a dead owner's, removed it and claimed the run too. These tests race claims on
purpose, many times, so that such a window shows.
"""

import multiprocessing as mp
import os
import subprocess
import sys
import time

from lbexp.store import HOST, Store


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _claim_all(root, rids, start, out):
    st = Store(root)
    start.wait()
    out.put(sorted(r for r in rids if st.claims.claim(r)))


def _race(root, rids, n=4):
    ctx = mp.get_context("fork")
    start, out = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_claim_all, args=(root, rids, start, out)) for _ in range(n)]
    for p in procs:
        p.start()
    time.sleep(0.3)
    start.set()
    won = [out.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    return won


def _assert_each_claimed_once(won, rids):
    claimed = [r for w in won for r in w]
    assert sorted(claimed) == sorted(rids), f"{len(claimed) - len(set(claimed))} runs claimed twice"


def test_fresh_claims_race(tmp_path):
    st = Store(tmp_path / "runs").open_for_writing()
    rids = [f"{i:016x}" for i in range(400)]
    _assert_each_claimed_once(_race(st.root, rids), rids)


def test_claims_of_a_dead_process_race(tmp_path):
    st = Store(tmp_path / "runs").open_for_writing()
    rids = [f"{i:016x}" for i in range(400)]
    dead = _dead_pid()
    for r in rids:
        (st.root / "claims" / r).write_text(f"{dead}@{HOST}")
    _assert_each_claimed_once(_race(st.root, rids), rids)


def test_a_claim_being_written_is_not_taken(tmp_path):
    st = Store(tmp_path / "runs").open_for_writing()
    path = st.root / "claims" / "00000000000000aa"
    path.touch()                            # its owner has created it and not yet written itself in
    assert not st.claims.claim(path.name)
    st.open_for_writing()                   # nor removed as an orphan
    assert path.exists()
    old = time.time() - 3600                # created an hour ago and never written: its owner died
    os.utime(path, (old, old))
    assert st.claims.claim(path.name)
    assert path.read_text() == f"{os.getpid()}@{HOST}"


def test_a_live_claim_is_kept_and_a_dead_one_taken(tmp_path):
    st = Store(tmp_path / "runs").open_for_writing()
    live, dead = st.root / "claims" / "live", st.root / "claims" / "dead"
    live.write_text(f"{os.getppid()}@{HOST}")
    dead.write_text(f"{_dead_pid()}@{HOST}")
    assert not st.claims.claim("live") and st.claims.claim("dead")
    other = st.root / "claims" / "other"
    other.write_text(f"{_dead_pid()}@another-host")   # another host's process: cannot be checked, kept
    assert not st.claims.claim("other")



def test_liveness_running_zombie_and_reaped(tmp_path):
    """A claim of an exited but unreaped process (a zombie) stays live until it is reaped; a pool
    worker's watcher takes a zombie sweep for gone (its launcher may never reap it)."""
    from lbexp.execution.worker import gone
    st = Store(tmp_path / "runs").open_for_writing()
    assert not gone(os.getpid()) and gone(_dead_pid())
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    (st.root / "claims" / "zombie").write_text(f"{child.pid}@{HOST}")
    deadline = time.time() + 30
    while not gone(child.pid) and time.time() < deadline:       # exited, not yet reaped
        time.sleep(0.05)
    assert gone(child.pid) and st.claims.state(st.root / "claims" / "zombie") == "live"
    assert child.wait() == 0 and st.claims.state(st.root / "claims" / "zombie") == "stale"
