"""The ball projection by its invariants, over random cases from a seeded generator."""

import numpy as np
import pytest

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


# --- the discrete projection along whole runs (kernel and reference perform the same operations) ---

from lbexp.api import compose, simulate  # noqa: E402

SHORT = ["horizon=0.2", "dropout.period=0.02", "dropout.until=0.1", "gains.gamma_switch=[0.1]",
         "metrics.transient_end=0.1", "solver.dt=1e-3", "offtraj.points=0", "record.interval=1e-3"]


# the paper's network and gains at margins 1.01 and 1.05, and a well-conditioned one where the
# projection acts in nearly every step
MOST = ["horizon=0.2", "dropout=none", "gains=constant", "metrics.transient_end=0.1", "offtraj.points=0",
        "network.init_std=0.316", "solver.dt=1e-3", "record.interval=1e-3"]
CASES = {"margin 1.01": (SHORT + ["projection.margin=1.01"], 0.25), "margin 1.05": (SHORT + ["projection.margin=1.05"], 0.25),
         "most steps": (MOST + ["projection.margin=1.0"], 0.6)}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_theta_hat_stays_in_the_ball_at_every_step(case, method, backend):
    overrides, share = CASES[case]
    res = simulate(compose(overrides + [f"solver.backend={backend}", f"solver={method}"]))
    m, norms = res.metrics, res.trajectories["theta_norm"].to_numpy()
    assert m["status"] == "ok" and len(norms) == 201               # every step recorded
    assert m["proj_active_share"] > share and m["proj_rescaled_share"] > share, (m["proj_active_share"], m["proj_rescaled_share"])
    assert np.max(norms) <= m["theta_bar"] * (1 + 1e-12), np.max(norms) / m["theta_bar"]


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_without_the_discrete_projection_theta_hat_would_leave_the_ball(method):
    """The continuous operator alone, run without the discrete projection (tests/test_definitions.py's
    loop, rescaling off): theta_hat leaves the ball by far more than rounding; with it, never."""
    from lbexp.config.plant import plant_of
    from lbexp.core import problem
    from tests.test_definitions import independent_projection_run
    cfg = compose(SHORT + ["projection.margin=1.05", f"solver={method}"])
    p = problem.build(cfg, plant_of(cfg))
    active, rescaled, _, ratio = independent_projection_run(p, method, discrete=False)
    assert active > 0 and rescaled == 0 and ratio > 1 + 1e-3, ratio
    _, _, _, kept = independent_projection_run(p, method, discrete=True)
    assert kept <= 1 + 1e-12 and simulate(cfg).metrics["proj_overshoot"] > 1e-3


@pytest.mark.parametrize("method, order", [("euler", 2), ("rk4", 1)])
def test_the_discrete_projection_converges_to_the_continuous_one(method, order):
    """The largest correction the rescaling makes vanishes as dt -> 0, so the continuous operator is
    what remains. Euler steps along the tangent (the projection acts at the step's start), which
    leaves the sphere by s^2 / (2 theta_bar): order 2. RK4's third stage is evaluated at a point
    the second stage's tangent puts just inside the ball, where the operator, discontinuous at the
    sphere, does not act: its outward component makes the correction order 1. The projection acts
    from the first step on (margin 1: theta_hat(0) on the sphere)."""
    base = ["horizon=0.05", "dropout=none", "gains=constant", "metrics.transient_end=0.025", "offtraj.points=0",
            "network.init_std=0.316", "projection.margin=1.0", "record.interval=0.005", f"solver={method}"]
    dts = [1e-3, 5e-4, 2.5e-4, 1.25e-4]
    over = [simulate(compose(base + [f"solver.dt={dt}"])).metrics["proj_overshoot"] for dt in dts]
    assert all(a > b > 0 for a, b in zip(over, over[1:])), over
    slope = np.polyfit(np.log(dts), np.log(over), 1)[0]
    assert abs(slope - order) < 0.2, (slope, over)
