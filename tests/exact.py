"""Exact comparison of two stores' results, where lbexp claims the same bits."""

import numpy as np

from lbexp.record.columns import MEASUREMENTS as NOT_BITS  # not results: no bits are claimed
from lbexp.record.columns import METRICS
from lbexp.store import Store


def assert_same_results(a, b):
    """Every metric of every run, and every trajectory, bit for bit (NaN equal to NaN)."""
    sa, sb = Store(a), Store(b)
    da = sa.summary().sort_values("run_id").reset_index(drop=True)
    db = sb.summary().sort_values("run_id").reset_index(drop=True)
    assert list(da["run_id"]) == list(db["run_id"]) and len(da)
    assert list(da["status"]) == list(db["status"])
    for m in METRICS:
        if m not in NOT_BITS:
            assert np.array_equal(da[m].to_numpy(float), db[m].to_numpy(float), equal_nan=True), m
    for rid in da["run_id"]:
        ta, tb = sa.trajectory(rid), sb.trajectory(rid)
        assert list(ta.columns) == list(tb.columns)
        assert np.array_equal(ta.to_numpy(), tb.to_numpy(), equal_nan=True), rid
