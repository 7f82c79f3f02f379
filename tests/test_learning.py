"""Does the network learn? The null baselines (frozen: Gamma = 0; feedback: no network) and the
learning diagnostics (theta_moved, learn_layers, sat_share, the per-layer table), in the kernel, the
reference and the batched kernel alike, checked against their definitions."""

import dataclasses
import math

import numpy as np
import pytest

from lbexp.api import compose
from lbexp.core import closed_loop, learning, network
from lbexp.core.compiled import host
from lbexp.execution import simulate as S

SHORT = ["network.init_std=0.316", "horizon=0.2", "solver.dt=1e-3", "metrics.transient_end=0.1", "offtraj.points=0"]


def _all(over, seeds=range(4)):
    """(problems, kernel results, reference results, batched results) for seeds."""
    cfgs = [compose(SHORT + over + [f"seed={s}"]) for s in seeds]
    ps = [S.prepare(c) for c in cfgs]
    return ps, [host.simulate(p) for p in ps], [closed_loop.simulate(p) for p in ps], host.simulate_batch(ps, len(ps))


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_frozen_leaves_theta_bit_for_bit_and_theta_moved_exactly_zero(method):
    ps, ks, rs, bs = _all(["variant=frozen", f"solver={method}"])
    for p, *runs in zip(ps, ks, rs, bs):
        for r in runs:
            assert np.array_equal(r.theta_final, p.theta0)
            assert np.array_equal(r.snap, np.broadcast_to(p.theta0, r.snap.shape))
            m = learning.summary(p, r)
            assert m["theta_moved"] == 0.0 and m["learn_layers"] == 0
        assert np.array_equal(runs[0].traj, runs[1].traj, equal_nan=True)
        assert np.array_equal(runs[0].traj, runs[2].traj, equal_nan=True)


def test_feedback_has_no_network_at_any_step():
    ps, ks, rs, bs = _all(["variant=feedback"])
    for p, *runs in zip(ps, ks, rs, bs):
        n = p.plant.n
        for r in runs:
            phi = r.traj[:, 1 + 4 * n:1 + 5 * n]
            assert np.all(phi == 0.0)
            # u = dx_d/dt - k_e e - k_s sgn(e) alone, recomputed from the trajectory
            for row in r.traj:
                t, e, u = row[0], row[1 + 2 * n:1 + 3 * n], row[1 + 5 * n:1 + 6 * n]
                xdd = np.empty(n)
                p.plant.xd_dot(t, xdd)
                assert np.array_equal(u, xdd - 0.0 - p.ke * e - p.ks * np.sign(e))
            assert np.array_equal(r.theta_final, p.theta0) and r.sat_steps == 0
        assert np.array_equal(runs[0].traj, runs[1].traj) and np.array_equal(runs[0].traj, runs[2].traj)


def test_diagnostics_agree_bit_for_bit_across_kernel_reference_and_batch():
    ps, ks, rs, bs = _all(["dropout.period=0.02", "dropout.until=0.1", "gains.gamma_switch=[0.1]"])
    for p, k, r, b in zip(ps, ks, rs, bs):
        assert k.sat_steps == r.sat_steps == b.sat_steps == p.n_steps
        assert k.sat_sum == r.sat_sum == b.sat_sum
        for x in (r, b):
            assert np.array_equal(k.snap, x.snap)
            ta, _ = learning.layer_table(p, k, closed_loop.snap_every(p))
            tb, _ = learning.layer_table(p, x, closed_loop.snap_every(p))
            assert np.array_equal(ta, tb)


def test_sat_share_and_learn_layers_at_the_authors_initialisation_and_at_the_papers():
    # the authors' U[0, 10) weights: hidden layers 2..25 at tanh = +-1, only the output layer adapts
    # (the reference backend: the 25-layer pass would take a minute to compile on an empty cache)
    res = S.simulate(compose(["variant=authors_dnn", "horizon=1.0", "offtraj.points=0", "solver.backend=reference"]))
    assert res.metrics["sat_share"] > 0.8 and res.metrics["learn_layers"] <= 2
    jac = res.layers[:, 1:27]
    assert np.all(jac[:, :24] < 1e-20) and np.all(jac[:, 25] > 1e-3)
    # the paper's N(0, 10) weights: every one of the 8 weight layers moves
    res = S.simulate(compose(["variant=dnn", "horizon=0.1", "offtraj.points=0"]))
    assert res.metrics["learn_layers"] == 8 and res.metrics["theta_moved"] > 0


def test_sat_share_is_its_definition():
    # the reference's count, recomputed at every step's start from theta_hat snapshots taken each step
    cfg = compose(SHORT + ["horizon=0.02", "record.interval=1e-3", "network.init_std=3.0",
                           "dropout.period=0.005", "dropout.until=0.01", "gains.gamma_switch=[0.01]"])
    p = S.prepare(cfg)
    r = host.simulate(p)
    assert closed_loop.snap_every(p) == 1
    sizes = tuple(int(s) for s in p.sizes)
    shares = []
    for k in range(p.n_steps):
        x = r.traj[k, 1:4]
        m = p.masks[p.mask_index(k)]
        h = np.concatenate([x, [1.0]]) @ network.unpack(r.snap[k], sizes)[0]
        kept = flat = 0
        for j in range(1, len(sizes) - 1):
            a = np.tanh(h)
            slope = 1.0 - a * a
            on = m[j - 1] != 0
            kept += on.sum()
            flat += (on & (slope < 1e-6)).sum()
            h = (a * m[j - 1]) @ network.unpack(r.snap[k], sizes)[j]
        shares.append(flat / kept)
    # np.tanh is not lbexp's tanh: a slope within rounding of the threshold could count differently
    assert r.sat_sum / r.sat_steps == pytest.approx(np.mean(shares), abs=1e-9)
    assert 0.05 < np.mean(shares) < 0.95          # a case where saturation is neither none nor total


def test_layer_norms_are_the_jacobians_blocks():
    rng = np.random.default_rng(3)
    sizes = (4, 6, 6, 6, 3)
    theta = rng.normal(0, 0.7, network.n_weights(sizes))
    xa = np.array([0.3, -0.5, 0.8, 1.0])
    masks = (rng.uniform(size=(3, 6)) < 0.6).astype(float)
    for code in (0, 1, 3):
        norms = network.layer_jacobian_norms(xa, theta, sizes, masks, code)
        J = network.jacobian_kron(xa, theta, sizes, masks, code)
        off = network.offsets(sizes)
        kron = [np.linalg.norm(J[:, off[j]:off[j + 1]]) for j in range(len(sizes) - 1)]
        assert np.allclose(norms, kron, rtol=1e-12)
        # and by central differences of Phi
        h = 1e-6
        fd = np.empty((sizes[-1], len(theta)))
        for i in range(len(theta)):
            d = np.zeros_like(theta)
            d[i] = h
            fd[:, i] = (network.phi(xa, theta + d, sizes, masks, code) - network.phi(xa, theta - d, sizes, masks, code)) / (2 * h)
        fdn = [np.linalg.norm(fd[:, off[j]:off[j + 1]]) for j in range(len(sizes) - 1)]
        assert np.allclose(norms, fdn, rtol=1e-6)


def test_the_summary_columns_reach_the_cli(tmp_path):
    from typer.testing import CliRunner

    from lbexp.cli import app
    r = CliRunner()
    store = tmp_path / "runs"
    out = r.invoke(app, ["run", "-m", *SHORT, "variant=frozen,feedback,dnn", "--store", str(store), "-q"])
    assert out.exit_code == 0, out.output
    ls = r.invoke(app, ["ls", "--store", str(store), "--columns", "variant,theta_moved,learn_layers,sat_share",
                        "--format", "csv"])
    assert ls.exit_code == 0 and "theta_moved" in ls.output, ls.output
    rows = {line.split(",")[0]: line.split(",") for line in ls.output.strip().splitlines()[1:]}
    assert float(rows["frozen"][1]) == 0.0 and float(rows["dnn"][1]) > 0
    q = r.invoke(app, ["query", "select count(*) from runs where learn_layers = 0", "--store", str(store)])
    assert q.exit_code == 0 and "2" in q.output, q.output


def test_null_verdicts_are_paired_by_seed_one_line_per_claim():
    import pandas as pd

    from lbexp.report.paper import null_rows, null_sentences
    rng = np.random.default_rng(2)
    seeds = list(rng.permutation(20))
    rows = []
    for v, scale in (("dnn", 0.5), ("dropout", 1.0), ("frozen", 1.0), ("feedback", 2.0)):
        for s in (seeds if v != "feedback" else seeds[::-1]):             # any row order
            base = 1.0 + 0.1 * s
            rows.append({"variant": v, "seed": s, "status": "ok",
                         **{m: base * scale * (1 + 0.01 * rng.normal()) for m in ("e_rms", "ferr_rms", "u_paper", "offtraj_rms")}})
    df = pd.DataFrame(rows)
    table = null_rows(df)
    lines = null_sentences(table)
    assert len(lines) == 3 and all(line.count("frozen") == 2 and line.count("feedback") == 2 for line in lines)
    by = {v: df[df["variant"] == v].set_index("seed").sort_index() for v in ("dnn", "dropout", "frozen", "feedback")}
    for r in table:
        null, ctl = by[r["null"]][r["metric"]], by[r["variant"]][r["metric"]]
        x = (np.log(null) - np.log(ctl)).to_numpy()
        walsh = [(x[i] + x[j]) / 2 for i in range(len(x)) for j in range(i, len(x))]
        assert r["effect"] == pytest.approx(100 * (1 - np.exp(-np.median(walsh))), rel=1e-12)
        assert r["family"] == "null baselines" and r["family_size"] == 4 * 4      # 4 comparisons, 4 metrics
    # the DNN (half the baselines' values) beats both; the Dropout DNN only feedback (twice its values)
    import re
    got = [float(x) for x in re.findall(r"beats \w+ \((-?[\d.]+) %", lines[0])]
    assert lines[0].startswith("tracking error (`e_rms`): the DNN beats frozen (") and len(got) == 3
    assert got == pytest.approx([50.0, 75.0, 50.0], abs=1.0)         # 1 - 0.5, 1 - 0.5 / 2, 1 - 1 / 2
    assert "the Dropout DNN does not significantly beat frozen" in lines[0]


def test_the_diagnostics_recomputed_from_theta_hat_and_the_snapshots():
    """theta_moved, learn_layers, sat_share and the layer table's t and moved_j from their
    definitions, with V_j(T), V_j(0) and the snapshots read back from the raw result."""
    from lbexp.config.plant import plant_of
    from lbexp.core import problem
    cfg = compose(SHORT + ["record.interval=1e-3"])
    p = problem.build(cfg, plant_of(cfg))
    raw = closed_loop.simulate(p)
    s = learning.summary(p, raw)
    sizes = tuple(int(x) for x in p.sizes)

    def rel(a, b):
        return math.sqrt(((a - b) ** 2).sum()) / math.sqrt((b ** 2).sum())
    assert s["theta_moved"] == pytest.approx(rel(raw.theta_final, p.theta0), rel=1e-13)
    moved = [rel(a, b) for a, b in zip(network.unpack(raw.theta_final, sizes), network.unpack(p.theta0, sizes))]
    assert s["learn_layers"] == sum(m > learning.LEARN_THRESHOLD for m in moved) and 0 < s["learn_layers"]
    assert s["sat_share"] == raw.sat_sum / raw.sat_steps
    every = closed_loop.snap_every(p)
    rows, cols = learning.layer_table(p, raw, every)
    assert np.allclose(rows[:, 0], np.arange(len(rows)) * every * p.dt, rtol=0, atol=1e-12)
    k1 = len(sizes) - 1
    for i in (1, len(rows) - 1):
        th = raw.snap[i]
        for j, (a, b) in enumerate(zip(network.unpack(th, sizes), network.unpack(p.theta0, sizes))):
            assert rows[i, 1 + k1 + j] == pytest.approx(rel(a, b), rel=1e-12), (i, j)


def test_learn_layers_counts_a_layer_only_past_the_threshold():
    from types import SimpleNamespace
    theta0 = np.ones(4 * 10 + 10 * 3)
    p = SimpleNamespace(sizes=(4, 10, 3), blocks=1, theta0=theta0)
    final = theta0.copy()
    final[:40] *= 1 + 2 * learning.LEARN_THRESHOLD          # V_0 moves by twice the threshold, V_1 not at all
    raw = SimpleNamespace(theta_final=final, sat_sum=0.0, sat_steps=0)
    s = learning.summary(p, raw)
    assert s["learn_layers"] == 1 and math.isnan(s["sat_share"])
    final[40:] *= 1 + 0.5 * learning.LEARN_THRESHOLD        # V_1 by half of it: still not learning
    assert learning.summary(p, raw)["learn_layers"] == 1


def test_a_fixed_run_whose_state_blows_up_gets_the_references_nans_bit_for_bit():
    # Gamma = 0 skips the backward pass (host.weights_fixed) only while delta0 is finite: here x
    # overflows within an RK4 step, delta0 = 0 * inf is NaN, and theta_hat must turn NaN as the
    # reference's does, in the single-seed and the batched loop alike
    over = ["horizon=3", "solver=rk4", "solver.dt=0.05", "record.interval=0.05", "solver.max_state=1e300",
            "projection=none", "variant=frozen", "network.init_std=1", "gains.ke=0.1", "offtraj.points=0"]
    cfgs = [compose(over + [f"seed={s}"]) for s in (0, 1, 4, 5)]      # 1 does not diverge: a lane that goes on
    ps = [S.prepare(c) for c in cfgs]
    assert all(host.weights_fixed(p) for p in ps)
    batch = host.simulate_batch(ps, 4)
    for p, b in zip(ps, batch):
        k, r = host.simulate(p), closed_loop.simulate(p)
        assert r.status == closed_loop.OK or np.isnan(r.theta_final).any()    # where it diverges, by the NaNs
        for run in (k, b):
            assert (run.status, run.stop_step) == (r.status, r.stop_step)
            for a, ref in ((run.theta_final, r.theta_final), (run.x_final, r.x_final), (run.traj, r.traj)):
                assert np.array_equal(a, ref, equal_nan=True)
    assert sum(np.isnan(b.theta_final).any() for b in batch) == 3


@pytest.mark.parametrize("variant", ["frozen", "feedback"])
def test_a_minus_zero_weight_is_not_fixed_and_ends_as_the_reference_has_it(variant):
    # -0 + 0 = +0: the one weight that adding dth = +-0 changes, so such a run takes every pass
    p = S.prepare(compose(SHORT + [f"variant={variant}"]))
    assert host.weights_fixed(p)
    theta0 = p.theta0.copy()
    theta0[[3, 200]] = -0.0
    p = dataclasses.replace(p, theta0=theta0)
    assert not host.weights_fixed(p)
    k, r = host.simulate(p), closed_loop.simulate(p)
    bits = np.ndarray.view
    assert np.array_equal(bits(k.theta_final, np.int64), bits(r.theta_final, np.int64))      # the zeros' signs too
    assert np.array_equal(k.traj, r.traj, equal_nan=True)
