"""The ball projection by its invariants, over random cases from a seeded generator."""

import numpy as np

from lbexp.core.projection import project


def test_identity_strictly_inside():
    rng = np.random.default_rng(0)
    for _ in range(100):
        th = rng.normal(size=20)
        tau = rng.normal(size=20)
        out, active = project(th, tau, 1.01 * np.linalg.norm(th))
        assert not active and np.array_equal(out, tau)


def test_on_boundary_never_outward_and_tangent():
    rng = np.random.default_rng(1)
    for _ in range(200):
        th = rng.normal(size=20)
        tau = rng.normal(size=20)
        out, active = project(th, tau, np.linalg.norm(th) * (1 - 1e-12))   # on the boundary, up to rounding
        assert th @ out <= 1e-12 * np.linalg.norm(th) * np.linalg.norm(tau)
        if th @ tau > 0:
            assert active
            assert abs(th @ out) <= 1e-12 * np.linalg.norm(th) * np.linalg.norm(tau)   # tangent
            # only the outward (normal) component was removed
            np.testing.assert_allclose(tau - out, th * (th @ tau) / (th @ th), rtol=1e-12, atol=1e-14)
        else:
            assert not active and np.array_equal(out, tau)


def test_inward_direction_untouched_outside():
    th = np.array([3.0, 4.0])
    tau = np.array([-1.0, 0.0])
    out, active = project(th, tau, 1.0)
    assert not active and np.array_equal(out, tau)
