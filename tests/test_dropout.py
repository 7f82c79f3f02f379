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


# -- the schedules from their definitions (core/dropout.py's docstring), called directly ---------
def _sched(policy, seed=0, period=4, until=18, depth=3, width=6, keep=2, file_masks=None):
    from lbexp.core import dropout
    return dropout.schedule(policy, np.random.default_rng(seed), period, until, depth, width, keep, file_masks)


def _kept_exactly(masks, keep):
    return np.array_equal(masks.sum(axis=2), np.full(masks.shape[:2], keep)) and np.isin(masks, (0, 1)).all()


def test_random_and_keep_last_follow_their_definition():
    import math
    for policy in ("random", "keep_last"):
        masks, sched, until = _sched(policy)
        periods = math.ceil(18 / 4)
        assert until == 18 and masks.shape == (periods + 1, 3, 6)
        assert np.array_equal(sched, np.arange(18) // 4)                     # a fresh mask every period
        assert _kept_exactly(masks[:periods], 2)                            # exactly keep in each layer
        assert all(not np.array_equal(masks[i], masks[i + 1]) for i in range(periods - 1))
        after = masks[periods - 1] if policy == "keep_last" else np.ones((3, 6))
        assert np.array_equal(masks[-1], after)                             # what holds after the window
    a, b = _sched("random", seed=1)[0], _sched("random", seed=2)[0]
    assert not np.array_equal(a, b) and np.array_equal(a, _sched("random", seed=1)[0])


def test_the_authors_cycle_follows_rdnn_func():
    c, until = 4, 18
    masks, sched, n = _sched("authors", period=c, until=until)
    fresh = list(range(c - 1, until, c))                                    # steps 3, 7, 11, 15
    assert n == until and len(masks) == len(fresh) + 2
    zeros, full = len(fresh), len(fresh) + 1
    assert not masks[zeros].any() and masks[full].all() and _kept_exactly(masks[:zeros], 2)
    for k in range(until):
        want = full if k < c - 1 else (fresh.index(k) if k in fresh else zeros)
        assert sched[k] == want, k


def test_file_masks_hold_one_period_each_for_at_most_p_periods():
    file_masks = np.zeros((3, 3, 6))
    file_masks[:, :, 0] = 1.0
    file_masks[1, :, 1] = 1.0
    masks, sched, until = _sched("file", period=4, until=30, file_masks=file_masks)
    assert until == 12                                                      # P periods, before `until`
    assert np.array_equal(masks[:3], file_masks) and masks[3].all()
    assert np.array_equal(sched, np.arange(12) // 4)
    assert _sched("file", period=4, until=6, file_masks=file_masks)[2] == 6


def test_authors_inits_differ_across_seeds_and_repeat_within_one():
    """network.init=authors: seed s draws from MATLAB's rng(s) (seed 0: its default stream 5489), so
    different seeds give different theta_hat(0) and the same seed the same, through problem.build."""
    over = ["horizon=0.01", "solver.dt=1e-3", "network.init=authors", "dropout.period=0.005", "dropout.until=0.01",
            "gains.gamma_switch=[0.005]", "metrics.transient_end=0.005", "projection=none"]
    th = {s: _problem(over + [f"seed={s}"]).theta0 for s in (0, 1, 2)}
    n = len(th[0])
    assert np.array_equal(th[0], 10.0 * np.random.RandomState(5489).random_sample(n))
    for s in (1, 2):
        assert np.array_equal(th[s], 10.0 * np.random.RandomState(s).random_sample(n))
    assert not np.array_equal(th[1], th[2]) and not np.array_equal(th[0], th[1])
    assert np.array_equal(_problem(over + ["seed=2"]).theta0, th[2])


def test_the_mask_in_force_at_step_k_is_written_once():
    """dropout.mask_at is the rule (the schedule's mask inside the window, the last after it and at
    the final sample), and the kernels, the reference and the diagnostics call it: no other module
    indexes the schedule by the step."""
    import re
    from pathlib import Path

    import lbexp
    from lbexp.core import dropout
    sched = np.array([3, 3, 1, 1, 2])
    for until, n_steps in ((5, 8), (5, 4), (0, 3), (5, 5)):
        got = [dropout.mask_at(k, sched, until, n_steps, 9) for k in range(n_steps + 1)]
        want = [int(sched[k]) if k < min(until, n_steps) else 9 for k in range(n_steps + 1)]
        assert got == want, (until, n_steps)
    root = Path(lbexp.__file__).parent
    users = {p.relative_to(root).as_posix() for p in root.rglob("*.py") if "mask_at(" in p.read_text()}
    assert {"core/compiled/kernel.py", "core/compiled/batched.py", "core/problem.py"} <= users
    indexing = [p.relative_to(root).as_posix() for p in root.rglob("*.py")
                if re.search(r"sched\[(k|n|step)\]", p.read_text()) and p.name != "dropout.py"]
    assert not indexing, indexing
