"""The two-link arm and the filtered-error controller, from their definitions: M, V_m, F_d written
out here; the kinetic energy conserved without friction and input (to RK4's order) and dissipated
by friction as q_dot^T F_d q_dot; the controller's error dynamics; kernel = reference bit for bit."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from lbexp.api import compose, simulate
from lbexp.cli import app
from lbexp.config.plant import plant_of
from lbexp.core import closed_loop, network, plants, problem
from lbexp.core.compiled import host
from lbexp.core.plants import two_link

P1, P2, P3, FD1, FD2 = 3.473, 0.196, 0.242, 5.3, 1.1      # the composite code's two_link.m
ARM = ["plant=two_link", "gains.alpha=5", "gains.ke=5", "gains.ks=0.5"]
SHORT = ["horizon=0.3", "solver.dt=1e-3", "dropout.period=0.05", "dropout.until=0.2", "gains.gamma_switch=[0.1]",
         "metrics.transient_end=0.1", "offtraj.points=10", "record.interval=1e-3"]
R = CliRunner()


def _by_hand(x, prm=(P1, P2, P3, FD1, FD2)):
    p1, p2, p3, fd1, fd2 = prm
    q2, qd = x[1], np.array(x[2:])
    c2, s2 = math.cos(q2), math.sin(q2)
    M = np.array([[p1 + 2 * p3 * c2, p2 + p3 * c2], [p2 + p3 * c2, p2]])
    Vm = np.array([[-p3 * s2 * qd[1], -p3 * s2 * (qd[0] + qd[1])], [p3 * s2 * qd[0], 0.0]])
    Fd = np.diag([fd1, fd2])
    return M, Vm, Fd, qd


@pytest.mark.parametrize("seed", range(5))
def test_the_arm_is_the_written_out_euler_lagrange_model(seed):
    x = np.random.default_rng(seed).uniform(-2, 2, 4)
    M, Vm, Fd, qd = _by_hand(x)
    f, g = np.empty(4), np.empty(4)
    two_link.f(x, f)
    np.testing.assert_allclose(f[:2], qd, rtol=0, atol=0)
    np.testing.assert_allclose(f[2:], -np.linalg.solve(M, (Vm + Fd) @ qd), rtol=1e-13, atol=1e-14)
    two_link.f_authors(x, g)                        # the composite code's drift: M^-1 left off
    np.testing.assert_allclose(g[2:], -(Vm + Fd) @ qd, rtol=1e-13, atol=1e-14)
    v, out = np.random.default_rng(seed + 10).normal(size=2), np.empty(2)
    two_link.mass(x, v, out)
    np.testing.assert_allclose(out, M @ v, rtol=1e-14)
    two_link.mass_inv(x, v, out)
    np.testing.assert_allclose(out, np.linalg.solve(M, v), rtol=1e-13)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # the property the Lyapunov analysis uses: M_dot - 2 V_m is skew-symmetric
    Mdot = np.array([[-2 * P3 * math.sin(x[1]) * x[3], -P3 * math.sin(x[1]) * x[3]],
                     [-P3 * math.sin(x[1]) * x[3], 0.0]])
    S = Mdot - 2 * Vm
    np.testing.assert_allclose(S + S.T, 0, atol=1e-14)


@pytest.mark.parametrize("seed", range(3))
def test_the_true_arm_under_uncertainty_is_the_model_with_its_own_parameters(seed):
    """f_with and mass_inv_with at parameters other than the nominal: the written-out model with
    those parameters, every one of them (mass, Coriolis and friction), and not the nominal arm."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2, 2, 4)
    prm = np.array([P1, P2, P3, FD1, FD2]) * rng.uniform(0.7, 1.3, 5)
    M, Vm, Fd, qd = _by_hand(x, prm)
    f, f0 = np.empty(4), np.empty(4)
    two_link.f_with(x, prm, f)
    two_link.f(x, f0)
    np.testing.assert_allclose(f[2:], -np.linalg.solve(M, (Vm + Fd) @ qd), rtol=1e-13, atol=1e-14)
    assert not np.allclose(f[2:], f0[2:], rtol=1e-6)
    for i in range(5):                 # each parameter moves the drift
        one = np.array([P1, P2, P3, FD1, FD2])
        one[i] *= 1.2
        g = np.empty(4)
        two_link.f_with(x, one, g)
        assert not np.array_equal(g, f0), i
    tau, out = rng.normal(size=2), np.empty(2)
    two_link.mass_inv_with(x, prm, tau, out)
    np.testing.assert_allclose(out, np.linalg.solve(M, tau), rtol=1e-13)
    g = np.empty(4)
    two_link.f_authors_with(x, prm, g)
    np.testing.assert_allclose(g[2:], -(Vm + Fd) @ qd, rtol=1e-13, atol=1e-14)


def _energy_drift(dt, friction, T=2.0):
    """|T(end) - T(0) - dissipated| of the arm without input: q_ddot = f_q + M^-1 F_d q_dot (friction
    off) or f_q (on), integrated by RK4 from this module's code."""
    def rhs(x):
        d, w = np.empty(4), np.empty(2)
        two_link.f(x, d)
        if not friction:
            two_link.mass_inv(x, np.array([FD1 * x[2], FD2 * x[3]]), w)
            d[2:] += w
        return d

    def kinetic(x):
        M = _by_hand(x)[0]
        return 0.5 * x[2:] @ M @ x[2:]

    x = np.array([0.3, -0.8, 1.5, -2.0])
    e0, lost = kinetic(x), 0.0
    for _ in range(round(T / dt)):
        k1 = rhs(x)
        k2 = rhs(x + dt / 2 * k1)
        k3 = rhs(x + dt / 2 * k2)
        k4 = rhs(x + dt * k3)
        if friction:        # dissipated power q_dot^T F_d q_dot, by Simpson's rule on the RK4 stages
            pw = [FD1 * y[2] ** 2 + FD2 * y[3] ** 2 for y in (x, x + dt / 2 * k2, x + dt * k3)]
            lost += dt / 6 * (pw[0] + 4 * pw[1] + pw[2])
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return abs(kinetic(x) - e0 + lost), e0


def test_kinetic_energy_is_conserved_without_friction_to_rk4s_order():
    d1, e0 = _energy_drift(0.02, friction=False)
    d2, _ = _energy_drift(0.01, friction=False)
    assert d1 < 1e-5 * e0 and 12 < d1 / d2 < 20, (d1, d2)       # 2^4 = 16: fourth order


def test_friction_dissipates_q_dot_fd_q_dot():
    # energy lost equals the dissipated work (the balance converges as dt shrinks); a wrong V_m would
    # leave an O(1) imbalance
    d1, e0 = _energy_drift(0.02, friction=True)
    d2, _ = _energy_drift(0.01, friction=True)
    assert d1 < 1e-3 * e0 and d2 < d1 / 3, (d1, d2)


def test_the_controller_gives_the_filtered_error_dynamics():
    # r_dot = (f - Phi_hat) - k_r r - e - k_s sgn(r): the closed loop the Lyapunov analysis needs
    cfg = compose(ARM + SHORT)
    p = problem.build(cfg, plant_of(cfg))
    rng = np.random.default_rng(4)
    x, t = rng.uniform(-1, 1, 4), 0.41
    dx, dth, e, f, ph, u, _ = closed_loop.evaluate(p, t, x, p.theta0, p.masks[0], 100.0)
    xd, xdd = np.empty(4), np.empty(4)
    p.plant.xd(t, xd)
    p.plant.xd_dot(t, xdd)
    assert np.array_equal(e, x[:2] - xd[:2])
    r = (x[2:] - xd[2:]) + p.alpha * e
    r_dot = (dx[2:] - xdd[2:]) + p.alpha * (x[2:] - xd[2:])
    np.testing.assert_allclose(r_dot, (f - ph) - p.ke * r - e - p.ks * np.sign(r), rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(dx[:2], x[2:], rtol=0, atol=0)
    np.testing.assert_allclose(u, _by_hand(x)[0] @ np.linalg.solve(_by_hand(x)[0], u), rtol=1e-13)
    # the update law: Gamma Phi'^T r (the network's Jacobian, 2 outputs of 4 inputs and a bias)
    J = network.jacobian_kron(network.augment(x, p.bias), p.theta0, tuple(int(s) for s in p.sizes), p.masks[0],
                              p.act_code)
    assert J.shape == (2, len(p.theta0))
    np.testing.assert_allclose(dth, 100.0 * J.T @ r, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("extra", [[], ["deviation.drift_without_minv=true"], ["solver=euler"],
                                   ["network.enabled=false", "dropout.period=null", "dropout.keep=null",
                                    "dropout.until=null"]], ids=["rk4", "authors_drift", "euler", "feedback"])
def test_kernel_equals_reference_bit_for_bit_on_the_arm(extra):
    cfg = compose(ARM + SHORT + ["network.depth=3", "network.width=6"] + extra)
    p = problem.build(cfg, plant_of(cfg))
    a, b = host.simulate(p), closed_loop.simulate(p)
    assert a.status == b.status == 0
    for field in ("traj", "sums", "theta_final", "x_final", "snap"):
        assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True), field
    assert (a.e_final, a.max_abs_u, a.sat_sum) == (b.e_final, b.max_abs_u, b.sat_sum)


def test_the_arm_tracks_and_its_metrics_follow_their_definitions():
    res = simulate(compose(ARM + SHORT + ["network.depth=3", "network.width=6", "horizon=2",
                                          "metrics.transient_end=1"]))
    m, tr = res.metrics, res.trajectories
    assert m["status"] == "ok" and res.metrics["batch"] == 1
    steps = tr.iloc[:-1]
    e = steps[["e1", "e2"]].to_numpy()
    assert m["e_rms"] == pytest.approx(math.sqrt(np.sum(e * e) / len(steps)), rel=1e-12)
    u = steps[["u1", "u2"]].to_numpy()
    assert m["u_max"] == np.max(np.abs(u))
    last = tr.iloc[-1]
    assert m["e_final"] == pytest.approx(math.hypot(last["e1"], last["e2"]), rel=1e-14)
    assert m["e_rms_steady"] < m["e_rms_transient"]           # the filtered-error loop converges
    assert list(tr.columns[:9]) == ["t", "x1", "x2", "x3", "x4", "x_d1", "x_d2", "x_d3", "x_d4"]
    assert "e3" not in tr.columns and "u3" not in tr.columns


def test_alpha_belongs_to_second_order_plants_only(tmp_path):
    for args, key in ((["plant=two_link"], "gains.alpha"), (["gains.alpha=5"], "gains.alpha"),
                      (["plant=two_link", "gains.alpha=-1"], "gains.alpha"),
                      (["deviation.drift_without_minv=true"], "deviation.drift_without_minv")):
        r = R.invoke(app, ["run", *args, "--store", str(tmp_path / "runs")])
        assert r.exit_code == 2 and r.output.startswith(f"error: {key}: ") and r.output.count("\n") == 1, r.output
    assert not (tmp_path / "runs").exists()
    assert plants.SECOND_ORDER == ("two_link",)


def test_the_off_trajectory_error_is_that_of_the_drifts_estimate():
    # ||f_q(x) - Phi(x)|| over the points: the network estimates q_ddot's drift, f's last m entries
    from lbexp.core.network import phi_batch
    from lbexp.core.offtraj import offtraj
    cfg = compose(ARM + SHORT + ["network.depth=3", "network.width=6"])
    p = problem.build(cfg, plant_of(cfg))
    X = problem.offtraj_points(cfg, p.plant, 25, 1.0)
    sizes = tuple(int(s) for s in p.sizes)
    F = np.empty_like(X)
    for i, x in enumerate(X):
        two_link.f(x, F[i])
    err = np.linalg.norm(F[:, 2:] - phi_batch(X, p.theta0, sizes, p.act_code, p.bias), axis=1)
    rms, mx = offtraj(p.plant, p.theta0, sizes, p.act_code, p.bias, X)
    assert rms == pytest.approx(math.sqrt(np.mean(err ** 2)), rel=1e-12) and mx == pytest.approx(err.max(), rel=1e-12)
