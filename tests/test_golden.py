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


def test_a_version_bump_moves_only_what_it_says():
    """NUMERICS_VERSION 3 added the discrete projection: a case in which theta_hat never left the
    ball (proj_rescaled_share = 0) must keep version 2's bits in every metric version 2 had, as
    run now (not only as recorded)."""
    old, new = (golden.load(v) for v in (2, 3))
    kept = 0
    for name in sorted(set(old) & set(new)):
        if float.fromhex(new[name]["values"]["proj_rescaled_share"]) == 0.0 and name in golden.SHORT_CASES:
            got = golden.compute(new[name]["overrides"])
            assert float.fromhex(got["proj_rescaled_share"]) == 0.0, name
            assert {k: got[k] for k in old[name]["values"]} == old[name]["values"], name
            kept += 1
    assert kept >= 1


@pytest.mark.parametrize("name", sorted(golden.SHORT_CASES))
def test_the_reference_backend_gives_the_recorded_values(name):
    """The numpy reference (an independent implementation, not bit-identical: another order of
    summation) against the same recorded values, to 1e-9 relative; integer counts exactly."""
    rec = _recorded()[name]
    got = golden.compute(rec["overrides"] + ["solver.backend=reference"])
    assert got["status"] == rec["values"]["status"]
    for k, want in rec["values"].items():
        if k in ("status", "traj_sha256"):
            continue
        if isinstance(want, int):
            assert got[k] == want, k
        else:
            a, b = float.fromhex(got[k]), float.fromhex(want)
            assert a == pytest.approx(b, rel=1e-9, abs=1e-12, nan_ok=True), (k, a, b)
