"""Mask schedule: n_j ones per layer, constant within a period, identity after the window."""

import numpy as np

from lbexp.api import compose
from lbexp.config.plant import plant_of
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


def test_keep_last_holds_the_last_mask_after_the_window(short):
    p = _problem(short + ["dropout.keep=3", "dropout.policy=keep_last"])
    r = _problem(short + ["dropout.keep=3"])
    last = p.masks[p.mask_index(p.until_steps - 1)]
    assert np.array_equal(p.masks[:-1], r.masks[:-1])            # the same draws as random
    for k in range(p.until_steps, p.n_steps):
        assert np.array_equal(p.masks[p.mask_index(k)], last)
    assert np.all(r.masks[r.mask_index(p.until_steps)] == 1.0)


def test_file_masks_hold_a_period_each_then_no_dropout(short, tmp_path):
    # 3 masks of 20 steps each, the second all zero; until = 100 steps, so dropout ends after 60
    rng = np.random.default_rng(1)
    masks = (rng.uniform(size=(3, 7, 10)) < 0.5).astype(float)
    masks[1] = 0.0
    path = tmp_path / "m.npz"
    np.savez(path, masks=masks)
    from lbexp.execution.simulate import prepare
    p = prepare(compose(short + ["dropout.policy=file", f"dropout.masks_file={path}"]))
    assert p.until_steps == 60
    for k in range(p.n_steps):
        want = masks[k // 20] if k < 60 else np.ones((7, 10))
        assert np.array_equal(p.masks[p.mask_index(k)], want), k


def test_authors_cycle_at_any_period(short):
    # a cycle of 5 steps (dt 1e-3, period 0.005): full for steps 0..3, a mask at 4, 9, 14, ..., zeros between
    p = _problem(short + ["dropout.keep=3", "dropout.policy=authors", "dropout.period=0.005"])
    kept = [p.masks[p.mask_index(k)].sum() for k in range(p.n_steps)]
    for k in range(p.n_steps):
        want = 70 if k < 4 or k >= p.until_steps else (21 if (k - 4) % 5 == 0 else 0)
        assert kept[k] == want, k


def test_authors_init_is_uniform_on_its_bounds_from_matlabs_stream():
    from lbexp.core.problem import draw_theta0
    a = draw_theta0(None, 1000, "authors", 1.0, seed=0)
    assert np.array_equal(a, 10.0 * np.random.RandomState(5489).random_sample(1000))
    b = draw_theta0(None, 1000, "authors", 1.0, -1.0, 1.0, seed=3)
    assert np.array_equal(b, -1.0 + 2.0 * np.random.RandomState(3).random_sample(1000))
    u = draw_theta0(np.random.default_rng(0), 100_000, "uniform", 1.0, 2.0, 5.0)
    assert u.min() >= 2.0 and u.max() < 5.0 and abs(u.mean() - 3.5) < 0.02
