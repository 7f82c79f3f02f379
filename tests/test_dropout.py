"""Mask schedule: n_j ones per layer, constant within a period, identity after the window."""

import numpy as np

from lbexp.api import compose
from lbexp.config.validate import plant_of
from lbexp.core import problem


def _problem(overrides):
    cfg = compose(overrides)
    return problem.build(cfg, plant_of(cfg))


def test_masks_keep_exactly_n_and_switch_on_schedule(short):
    p = _problem(short + ["dropout.keep=3"])
    assert p.period_steps == 20 and p.until_steps == 100
    for k in range(p.n_steps):
        m = p.masks[p.mask_index(k)]
        if k < p.until_steps:
            assert np.all(m.sum(axis=1) == 3)
            assert p.mask_index(k) == p.mask_index(k - k % p.period_steps)   # constant within a period
        else:
            assert np.all(m == 1.0)
    distinct = {p.masks[i].tobytes() for i in range(5)}
    assert len(distinct) > 1


def test_same_seed_same_initial_weights_with_and_without_dropout(short):
    a = _problem(short + ["seed=7"])
    plain = [o for o in short if not o.startswith(("dropout.", "gains."))]
    b = _problem(plain + ["seed=7", "dropout=none", "gains=constant"])
    c = _problem(short + ["seed=8"])
    assert np.array_equal(a.theta0, b.theta0)
    assert not np.array_equal(a.theta0, c.theta0)
    assert b.masks.shape[0] == 1 and np.all(b.masks == 1.0)


def test_dropout_over_whole_run(short):
    p = _problem(short + ["dropout.until=inf"])
    assert p.until_steps == p.n_steps
    assert all(p.masks[p.mask_index(k)].sum() < p.masks.shape[1] * p.masks.shape[2] for k in range(p.n_steps))
