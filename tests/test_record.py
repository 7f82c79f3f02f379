"""record.interval decides what is stored, never what is computed (docs/store.md, "What a run stores").

Every metric is summed in the loop at every step, so a run recorded every 10 ms (the default) has the
metrics of the same run recorded every 1 ms bit for bit, and its trajectory is every tenth row of
the finer one: the store loses samples, never a number a report reads. Checked through the
single-seed kernel, the seed-batched kernel and the numpy reference, and on the layer table."""

import numpy as np
import pytest

from lbexp.api import compose
from lbexp.config.schema import RecordConfig
from lbexp.execution.simulate import lanes, simulate, simulate_batch
from lbexp.status import Status

# 1 s at the default dt (1e-4 s): 10,000 steps, masks switching, the gain switch inside the horizon.
# Both grids then put theta_hat's snapshots (the layer table) every 100 steps.
BASE = ["horizon=1", "offtraj.points=20", "metrics.transient_end=0.4"]
DROPOUT = ["dropout.until=0.6", "gains.gamma_switch=[0.5]"]
VARIANTS = {"dropout": DROPOUT, "dnn": [], "feedback": []}


def _same(a, b):
    assert sorted(a.metrics) == sorted(b.metrics)
    for key in a.metrics:
        if key == "wall_s":
            continue
        if not isinstance(a.metrics[key], (int, float)):
            assert a.metrics[key] == b.metrics[key], key
            continue
        assert np.array_equal(np.float64(a.metrics[key]), np.float64(b.metrics[key]), equal_nan=True), key


def _pair(overrides, run):
    fine = run([f"record.interval={1e-3}"] + overrides)
    coarse = run([f"record.interval={1e-2}"] + overrides)
    return fine, coarse


def _check(fine, coarse):
    """Whether the layer tables are on the same steps (else the coarse one's are a subset)."""
    _same(fine, coarse)
    assert coarse.traj.shape[0] == (fine.traj.shape[0] - 1) // 10 + 1
    assert np.array_equal(coarse.traj, fine.traj[::10], equal_nan=True)
    # the layer table is on theta_hat's snapshots, every m-th sample with at most 100 intervals: the
    # same steps on both grids when the coarse one has 100 intervals or more, else a subset of them
    assert coarse.layer_columns[0] == "t"
    at = np.isin(fine.layers[:, 0], coarse.layers[:, 0])
    assert at.sum() == coarse.layers.shape[0]
    assert np.array_equal(coarse.layers, fine.layers[at], equal_nan=True)
    return at.all()


def test_the_default_records_on_the_papers_grid():
    assert RecordConfig().interval == 0.01 == compose([]).metrics.paper_dt


@pytest.mark.parametrize("variant", VARIANTS)
def test_single_seed_metrics_do_not_depend_on_the_recording_grid(variant):
    def run(extra):
        return simulate(compose(BASE + VARIANTS[variant] + [f"variant={variant}", "solver.batch=1"] + extra))
    assert _check(*_pair([], run))


def test_a_divergence_is_found_at_the_same_step_whatever_the_grid():
    # Euler at 1 ms with k_e dt = 1.99, at the edge of its stability: the state leaves max_state
    # between two samples of the coarse grid; diverged_at and the NaN rows after it agree
    def run(extra):
        return simulate(compose(["horizon=0.2", "offtraj.points=0", "solver=euler", "solver.dt=1e-3", "gains.ke=1990",
                                 "metrics.transient_end=0.1", "dropout.period=0.02", "dropout.until=0.1",
                                 "gains.gamma_switch=[0.1]"] + extra))
    fine, coarse = _pair([], run)
    at = fine.metrics["diverged_at"]
    assert fine.metrics["status"] == Status.DIVERGED and round(at / 0.01) * 0.01 != at
    assert not _check(fine, coarse)      # 0.2 s: 20 coarse intervals, so 21 of the fine table's 101 rows


def test_batched_lanes_do_not_depend_on_the_recording_grid():
    def run(extra):
        return simulate_batch([compose(BASE + DROPOUT + extra + [f"seed={s}"]) for s in range(3)])
    fine, coarse = _pair([], run)
    assert fine[0].metrics["batch"] == (3 if lanes(compose(BASE + DROPOUT)) > 1 else 1)
    for a, b in zip(fine, coarse):
        assert _check(a, b)


def test_the_reference_backend_does_not_depend_on_the_recording_grid():
    def run(extra):
        return simulate(compose(["horizon=0.1", "offtraj.points=5", "solver.backend=reference", "dropout.period=0.02",
                                 "dropout.until=0.06", "gains.gamma_switch=[0.05]", "metrics.transient_end=0.05"]
                                + extra))
    fine, coarse = _pair([], run)
    _same(fine, coarse)
    assert np.array_equal(coarse.traj, fine.traj[::10], equal_nan=True)
