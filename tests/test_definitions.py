"""Numerics checked from their definitions, by formulas written out here, not by the code under test:
the network with masks and bias, the closed loop's right-hand side at one point, every summary
metric recomputed from a trajectory recorded at every step, and the projection's invariant."""

import math

import numpy as np
import pytest

from lbexp.api import compose, simulate
from lbexp.config.plant import plant_of
from lbexp.core import activations, closed_loop, network, problem

SHORT = ["horizon=0.2", "dropout.period=0.02", "dropout.until=0.1", "gains.gamma_switch=[0.1]",
         "metrics.transient_end=0.1", "solver.dt=1e-3", "offtraj.points=0"]


def _tiny(theta_bar=None):
    ov = SHORT + ["network.depth=2", "network.width=3", "dropout.keep=2"]
    if theta_bar is not None:
        ov.append(f"projection.theta_bar={theta_bar}")
    cfg = compose(ov)
    p = problem.build(cfg, plant_of(cfg))
    return cfg, p


def test_forward_with_masks_and_bias_is_the_written_out_formula():
    _, p = _tiny()
    rng = np.random.default_rng(3)
    theta = rng.normal(0, 0.7, network.n_weights(tuple(p.sizes)))
    x = np.array([0.3, -1.2, 0.8])
    masks = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    # Phi = V2^T R2 tanh(V1^T R1 tanh(V0^T [x; 1])), V0: 4 x 3, V1: 3 x 3, V2: 3 x 3, stacked row by row
    V0, V1, V2 = theta[:12].reshape(4, 3), theta[12:21].reshape(3, 3), theta[21:30].reshape(3, 3)
    xa = [x[0], x[1], x[2], 1.0]
    a1 = [masks[0][k] * math.tanh(sum(V0[i][k] * xa[i] for i in range(4))) for k in range(3)]
    a2 = [masks[1][k] * math.tanh(sum(V1[i][k] * a1[i] for i in range(3))) for k in range(3)]
    phi = [sum(V2[i][m] * a2[i] for i in range(3)) for m in range(3)]
    got = network.phi(network.augment(x, True), theta, tuple(p.sizes), masks, activations.CODE["tanh"])
    np.testing.assert_allclose(got, phi, rtol=1e-14, atol=1e-15)


def _hand_rhs(p, t, x, theta, masks, gamma):
    """The paper's closed loop at one point, every quantity written out (depth 2, width 3, tanh)."""
    x1, x2, x3 = x
    f = np.array([x1 * x2 * x2 * math.tanh(x2) + math.sin(x1) ** 2,
                  math.cos(x1 + x2 + x3) ** 3 - math.exp(x2) ** 2 + x1 * x2,
                  x3 * x3 * math.log(1.0 + abs(x1 - x2))])
    xd = np.array([math.sin(2 * t), -math.cos(t), math.sin(3 * t) + math.cos(-2 * t)])
    xdd = np.array([2 * math.cos(2 * t), math.sin(t), 3 * math.cos(3 * t) - 2 * math.sin(2 * t)])
    e = x - xd
    V0, V1, V2 = theta[:12].reshape(4, 3), theta[12:21].reshape(3, 3), theta[21:30].reshape(3, 3)
    xa = np.array([x1, x2, x3, 1.0])
    t1 = np.tanh(V0.T @ xa)
    a1 = masks[0] * t1
    t2 = np.tanh(V1.T @ a1)
    a2 = masks[1] * t2
    phi = V2.T @ a2
    u = xdd - phi - p.ke * e - p.ks * np.sign(e)
    # tau = Gamma Phi'^T e: dPhi/dV2[k, m] = a2_k (output m); chain rule through R2, tanh', V1, R1, tanh', V0
    ge = gamma * e
    g2 = np.outer(a2, ge)
    d2 = masks[1] * (1 - t2 ** 2) * (V2 @ ge)
    g1 = np.outer(a1, d2)
    d1 = masks[0] * (1 - t1 ** 2) * (V1 @ d2)
    g0 = np.outer(xa, d1)
    tau = np.concatenate([g0.ravel(), g1.ravel(), g2.ravel()])
    acts = bool(theta @ theta >= p.theta_bar ** 2 and theta @ tau > 0)
    if acts:
        tau = tau - theta * (theta @ tau) / (theta @ theta)
    return f + u, tau, e, f, phi, u, acts


@pytest.mark.parametrize("theta_bar", [None, 0.5])
def test_the_closed_loop_right_hand_side_at_one_point(theta_bar):
    _, p = _tiny(theta_bar)
    rng = np.random.default_rng(1)                  # a point where theta^T tau > 0
    theta = rng.normal(0, 0.8, network.n_weights(tuple(p.sizes)))
    x, t, gamma = np.array([0.4, 0.2, -0.7]), 0.37, 100.0
    masks = p.masks[0]
    dx, dth, e, f, ph, u, active = closed_loop.evaluate(p, t, x, theta, masks, gamma)
    want = _hand_rhs(p, t, x, theta, masks, gamma)
    for got, w in zip((dx, dth, e, f, ph, u), want):
        np.testing.assert_allclose(got, w, rtol=1e-12, atol=1e-12)
    assert active == want[-1] == (theta_bar is not None)


def _every_step(extra=()):
    cfg = compose(SHORT + ["record.interval=1e-3", *extra])
    res = simulate(cfg)
    return cfg, res.metrics, res.trajectories


def _seq_sum(v):
    """Left-to-right sum, the order in which the loop accumulates over steps."""
    return float(np.cumsum(v)[-1]) if len(v) else 0.0


@pytest.mark.parametrize("extra", [[], ["solver=euler"], ["variant=dnn", "dropout.period=null", "dropout.keep=null",
                                                          "dropout.until=null", "gains=constant",
                                                          "gains.gamma_switch=[]"],
                                   ["plant=two_link", "gains.alpha=5", "gains.ke=5", "network.depth=3", "network.width=6"]],
                         ids=["rk4", "euler", "dnn", "two_link"])
def test_summary_metrics_recomputed_from_a_trajectory_of_every_step(extra):
    cfg, m, tr = _every_step(extra)
    n, dt = sum(1 for c in tr.columns if c[0] == "u" and c[1:].isdigit()), cfg.solver.dt   # 3, or the arm's 2
    assert n == (2 if "plant=two_link" in extra else 3)
    steps = tr.iloc[:-1]                          # the row at t = T starts no step
    tr_end = round(cfg.metrics.transient_end / dt)
    assert len(steps) == round(cfg.horizon / dt)
    cols = range(1, n + 1)
    q = {"e": steps[[f"e{i}" for i in cols]].to_numpy(),
         "ferr": (steps[[f"f{i}" for i in cols]].to_numpy() - steps[[f"phi_hat{i}" for i in cols]].to_numpy()),
         "u": steps[[f"u{i}" for i in cols]].to_numpy()}
    for name, v in q.items():
        sq = v * v
        tr_sums = [_seq_sum(sq[:tr_end, i]) for i in range(n)]
        st_sums = [_seq_sum(sq[tr_end:, i]) for i in range(n)]
        total = [a + b for a, b in zip(tr_sums, st_sums)]
        # definition: sqrt(sum_i mean_t q_i(t)^2), over all steps, the transient and the steady ones
        # sum(): 0.0 + a + b (+ c), the components in order, as metrics.summarize adds them
        assert m[f"{name}_rms"] == math.sqrt(sum(total) / len(steps))
        assert m[f"{name}_rms_transient"] == math.sqrt(sum(tr_sums) / tr_end)
        assert m[f"{name}_rms_steady"] == math.sqrt(sum(st_sums) / (len(steps) - tr_end))
    # the paper's convention: sqrt(sum_t (1/n) sum_i u_i^2) over its 0.01 s grid = u_rms sqrt(N_paper / n)
    n_paper = cfg.horizon / cfg.metrics.paper_dt
    assert m["u_paper"] == pytest.approx(m["u_rms"] * math.sqrt(n_paper / n), rel=1e-14)
    assert m["u_paper_transient"] == pytest.approx(
        m["u_rms_transient"] * math.sqrt(cfg.metrics.transient_end / cfg.metrics.paper_dt / n), rel=1e-14)
    assert m["u_max"] == np.max(np.abs(q["u"]))
    last = tr.iloc[-1]
    assert m["e_final"] == pytest.approx(math.sqrt(sum(last[f"e{i}"] ** 2 for i in cols)), rel=1e-14)
    assert m["theta0_norm"] == pytest.approx(tr["theta_norm"].iloc[0], rel=1e-14)
    assert math.isnan(m["diverged_at"]) and m["status"] == "ok"
    # the projection's shares: acting needs ||theta_hat|| on or outside the ball at t_n
    outside = (steps["theta_norm"] >= m["theta_bar"] * (1 - 1e-12)).mean()
    assert 0.0 <= m["proj_active_share"] <= outside + 1e-15
    assert m["rhs_evals"] == len(steps) * (1 if extra == ["solver=euler"] else 4)


def test_a_diverged_run_stops_where_its_trajectory_ends():
    # the authors' Euler step, without the projection (whose discrete form keeps theta_hat bounded)
    cfg = compose(["variant=dnn", "solver=euler", "solver.dt=0.01", "horizon=2", "record.interval=0.01",
                   "metrics.transient_end=1", "offtraj.points=0", "projection=none", "seed=0"])
    res = simulate(cfg)
    m, tr = res.metrics, res.trajectories
    assert m["status"] == "diverged"
    finite = np.isfinite(tr[["x1", "x2", "x3"]].to_numpy()).all(axis=1)
    first_missing = int(np.argmin(finite))      # rows are written up to the step that left the bound
    assert not finite[first_missing:].any()
    assert first_missing > 0 and m["diverged_at"] == pytest.approx(tr["t"].iloc[first_missing - 1] + 0.01, abs=1e-12)


def independent_projection_run(p, method, discrete=True):
    """A run written here from the definitions of the ball projection, calling none of lbexp's
    projection code: the right-hand side without projection (closed_loop.evaluate of the problem
    with theta_bar = inf), then the continuous operator of Krstic et al. (on or outside the sphere,
    within 1e-12, and theta^T tau > 0: the outward component removed from Gamma tau, Gamma = gamma I),
    one step, then (discrete) theta_hat outside the ball scaled back onto it. Sums by numpy, not by
    lbexp's lanes. Returns (steps the operator acted at, steps rescaled, largest relative excess,
    largest ||theta_hat|| / theta_bar the run carries from a step to the next)."""
    import dataclasses

    from lbexp.core import integrate
    free = dataclasses.replace(p, theta_bar=math.inf)
    n = len(p.x0)
    y = np.concatenate([p.x0, p.theta0])
    active = rescaled = 0
    worst = ratio = 0.0
    bar2 = p.theta_bar ** 2

    def on_or_out(th, dth):
        return float(th @ th) >= bar2 * (1 - 1e-12) and float(th @ dth) > 0

    for k in range(p.n_steps):
        masks, gamma = p.masks[p.mask_index(k)], closed_loop.gamma_at(p, k)

        def F(t, v, m=masks, g=gamma):
            dx, dth = closed_loop.evaluate(free, t, v[:n], v[n:], m, g)[:2]
            th = v[n:]
            if on_or_out(th, dth):
                dth = dth - th * (float(th @ dth) / float(th @ th))
            return np.concatenate([dx, dth])
        th0 = y[n:]
        active += on_or_out(th0, closed_loop.evaluate(free, k * p.dt, y[:n], th0, masks, gamma)[1])
        y = integrate.STEP[method](F, k * p.dt, y, p.dt)
        norm = float(np.sqrt(y[n:] @ y[n:]))
        if discrete and norm > p.theta_bar:
            rescaled += 1
            worst = max(worst, norm / p.theta_bar - 1)
            y[n:] *= p.theta_bar / norm
        ratio = max(ratio, float(np.sqrt(y[n:] @ y[n:])) / p.theta_bar)
    return active, rescaled, worst, ratio


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_projection_shares_counted_by_an_independent_loop(method):
    """proj_active_share, proj_rescaled_share and proj_overshoot against a run written from their
    definitions (independent_projection_run): the share of steps whose start the projection acts at,
    of steps after which theta_hat is scaled back, and the largest relative excess. numpy's sums and
    lbexp's lanes round differently: the counts must agree exactly, the excess to 1e-9."""
    cfg = compose(SHORT + ["projection.margin=1.01", f"solver={method}", "network.depth=2", "network.width=3",
                           "dropout.keep=2"])
    p = problem.build(cfg, plant_of(cfg))
    active, rescaled, worst, ratio = independent_projection_run(p, method)
    m = simulate(cfg).metrics
    assert active > 0 and rescaled > 0 and ratio <= 1 + 1e-12
    assert m["proj_active_share"] == active / p.n_steps and m["proj_rescaled_share"] == rescaled / p.n_steps
    assert m["proj_overshoot"] == pytest.approx(worst, rel=1e-9)


def test_the_feedback_baselines_offtraj_error_is_norm_f_and_its_run_ids_are_new(monkeypatch):
    """network.enabled=false: Phi_hat = 0, so offtraj_rms is the RMS of ||f|| at the points (the
    amendment feedback_offtraj of NUMERICS_VERSION 3), and only those runs' ids moved."""
    from lbexp.record import identity
    over = ["horizon=0.05", "solver.dt=1e-3", "offtraj.points=40", "network.enabled=false", "dropout=none"]
    cfg = compose(over)
    res = simulate(cfg)
    p = plant_of(cfg)
    X = problem.offtraj_points(cfg, p, 40, float(cfg.offtraj.radius))
    F = np.array([_f(p, x) for x in X])
    norms = np.sqrt((F ** 2).sum(axis=1))
    assert res.metrics["offtraj_rms"] == pytest.approx(math.sqrt(np.mean(norms ** 2)), rel=1e-12)
    assert res.metrics["offtraj_max"] == pytest.approx(norms.max(), rel=1e-12)
    plain = compose(over[:3] + ["dropout=none"])
    ids = identity.run_id(cfg, numerics=3), identity.run_id(plain, numerics=3)
    at_2, at_4 = identity.run_id(cfg, numerics=2), identity.run_id(cfg, numerics=4)
    monkeypatch.setattr(identity, "AMENDMENTS", {})
    assert identity.run_id(cfg, numerics=3) != ids[0] and identity.run_id(plain, numerics=3) == ids[1]
    # an amendment of version 3 leaves the other versions' ids: version 4 holds it from the start
    assert identity.run_id(cfg, numerics=2) == at_2 and identity.run_id(cfg, numerics=4) == at_4


def _f(plant, x):
    out = np.empty(plant.n)
    plant.f(x, out)
    return out


def test_docs_list_every_key_kept_out_of_the_run_id_at_its_neutral_value():
    import re
    from pathlib import Path

    from lbexp.record import identity
    text = (Path(__file__).parent.parent / "docs" / "metrics.md").read_text()
    para = text[text.index("Keys added after the first stores"):text.index("tests/test_definitions.py holds")]
    for group, key in identity.NEUTRAL:
        named = (f"`{group}.{key}`" in para or (group == "deviation" and "`deviation.*`" in para)
                 or (group == "disturbance" and f"`{key}`" in para))
        assert named, (group, key)
    assert re.search(r"eight `disturbance\.\*` keys", para)
    assert sum(1 for g, _ in identity.NEUTRAL if g == "disturbance") == 8
