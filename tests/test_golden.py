"""Pinned runs give their recorded bits: a change of numerics fails here until NUMERICS_VERSION is
bumped and the new values recorded (python -m tests.golden; see tests/golden/__init__.py)."""

import json

import pytest

from lbexp import NUMERICS_VERSION
from tests import golden


def _recorded():
    p = golden.path(NUMERICS_VERSION)
    if not p.exists():
        pytest.fail(f"no golden values for NUMERICS_VERSION {NUMERICS_VERSION}: record them with "
                    "`python -m tests.golden` once the numerics are final")
    return golden.load(NUMERICS_VERSION)


@pytest.mark.parametrize("name", sorted(golden.CASES))
def test_pinned_runs_give_their_recorded_bits(name):
    rec = _recorded()[name]
    assert rec["overrides"] == golden.CASES[name], "a case's overrides changed: record under a new version"
    got = golden.compute(rec["overrides"])
    diff = {k: (rec["values"].get(k), v) for k, v in got.items() if rec["values"].get(k) != v}
    assert not diff, (f"{name}: these values moved without a NUMERICS_VERSION bump (recorded, now): {diff}")
    assert set(got) == set(rec["values"])


def test_every_version_recorded_is_distinct():
    # two versions with identical golden values mean a bump without a change of numerics, or a
    # change of numerics that these cases do not see
    files = sorted(golden.DIR.glob("numerics_*.json"))
    values = [json.dumps({k: v["values"] for k, v in json.loads(f.read_text()).items()}, sort_keys=True) for f in files]
    assert len(set(values)) == len(values), [f.name for f in files]


def test_version_3_moved_only_what_it_said():
    """NUMERICS_VERSION 3 added the discrete projection: a case in which theta_hat never left the
    ball (proj_rescaled_share = 0) kept version 2's bits in every metric version 2 had (as recorded:
    version 3's code is gone)."""
    old, new = (golden.load(v) for v in (2, 3))
    kept = 0
    for name in sorted(set(old) & set(new)):
        if float.fromhex(new[name]["values"]["proj_rescaled_share"]) == 0.0 and name in golden.SHORT_CASES:
            assert {k: new[name]["values"][k] for k in old[name]["values"]} == old[name]["values"], name
            kept += 1
    assert kept >= 1


# what NUMERICS_VERSION 4 (no CPU-dependent arithmetic) may move in a run whose projection never acts:
# ||theta_hat(0)|| exactly rounded (theta_bar with it, the radius never reached), and the
# off-trajectory error's points and products in lbexp's order
MOVED_BY_4 = {"theta_bar", "theta0_norm", "offtraj_rms", "offtraj_max"}


def test_version_4_moves_only_what_it_says():
    """As run now: a case whose projection never acted keeps version 3's bits in everything else,
    its trajectory included; where it acted, theta_bar's last bit may move the trajectory too."""
    old = golden.load(3)
    kept = 0
    for name, case in sorted(old.items()):
        v = case["values"]
        if float.fromhex(v["proj_active_share"]) == 0.0 and float.fromhex(v["proj_rescaled_share"]) == 0.0:
            got = golden.compute(case["overrides"])
            assert {k: got[k] for k in v if k not in MOVED_BY_4} == {k: x for k, x in v.items() if k not in MOVED_BY_4}, name
            kept += 1
    assert kept >= 2


@pytest.mark.parametrize("name", sorted(golden.SHORT_CASES))
def test_the_reference_backend_gives_the_recorded_bits(name):
    """The numpy reference (an independent implementation of the same operations in the same order)
    gives every recorded value and the trajectory's digest bit for bit: since NUMERICS_VERSION 4 the
    metrics, theta_bar and the off-trajectory error are computed in one order for both (core/sums.py)."""
    rec = _recorded()[name]
    got = golden.compute(rec["overrides"] + ["solver.backend=reference"])
    assert got == rec["values"]
