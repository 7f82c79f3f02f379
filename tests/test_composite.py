"""The composite Lb-DNN family (core/composite.py): against the lab's code under Octave, kernel =
reference, Gamma's invariants along whole runs, the network with a bias on every layer, the test
set's metric from its definition, and the refusals."""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from lbexp import api
from lbexp.core import activations, composite, problem
from lbexp.core.compiled import host
from lbexp.execution import simulate as sim

from .helpers import invoke

DATA = Path(__file__).parent / "data" / "composite"


def cfg_of(*overrides, experiment="composite_authors", variant="comp_composite"):
    return api.compose([f"experiment={experiment}", f"variant={variant}", *overrides])


# --- the lab's code, under GNU Octave (tests/data/composite/make_traces.py) -----------------------

@pytest.fixture(scope="module")
def traces():
    return np.load(DATA / "traces.npz")


def _rel(a, b):
    """The largest difference relative to the trace's largest value (test_resnet_code's measure): per
    step, a norm passing near zero would inflate the ratio without any error growing."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _cols(res, names):
    return res.traj[:, [res.columns.index(c) for c in names]]


@pytest.mark.parametrize("size", ["5x5", "10x10"])
@pytest.mark.parametrize("law", ["Traditional", "Composite"])
def test_octave_traces(traces, size, law):
    """lbexp's kernel against DNNSim.m run under Octave, 100 steps from lbexp's own theta_hat(0)
    and test set: ||e||, ||f - Phi||, ||u|| per step and ||Gamma|| after each update to 1e-12 of
    each trace's largest value."""
    depth, width = (int(v) for v in size.split("x"))
    steps = json.loads((DATA / "provenance.json").read_text())["steps"]
    cfg = cfg_of(f"horizon={steps * 0.01}", f"network.depth={depth}", f"network.width={width}",
                 variant="comp_" + law.lower())
    p = sim.prepare(cfg)
    assert np.array_equal(p.theta0, traces[f"{size}_theta0"])          # the inputs the code was given
    assert np.array_equal(problem.testset_points(cfg, 4), traces[f"{size}_xrand"])
    res = sim.simulate(cfg, p)
    t = lambda name: traces[f"{size}_{law}_{name}"]     # noqa: E731
    e = np.linalg.norm(_cols(res, ["e1", "e2"])[:steps], axis=1)
    ferr = np.linalg.norm(_cols(res, ["f1", "f2"])[:steps] - _cols(res, ["phi_hat1", "phi_hat2"])[:steps], axis=1)
    u = np.linalg.norm(_cols(res, ["u1", "u2"])[:steps], axis=1)
    assert _rel(e[1:], np.linalg.norm(t("e"), axis=1)[1:]) < 1e-12      # e(0) is the same x(0) - x_d(0)
    assert _rel(ferr, np.linalg.norm(t("ferr"), axis=1)) < 1e-12
    assert _rel(u, np.linalg.norm(t("u"), axis=1)) < 1e-12
    assert abs(res.metrics["testset_ferr"] - t("test")[-1]) / t("test")[-1] < 1e-12
    if law == "Composite":
        assert _rel(_cols(res, ["gamma_norm"])[1:steps + 1, 0], t("gnorm")) < 1e-12
    else:
        assert t("gnorm").size == 0


# --- kernel = reference ------------------------------------------------------------------------

CASES = {
    "authors composite 5x5": ("composite_authors", "comp_composite", ["network.depth=5", "network.width=5", "horizon=0.5"]),
    "authors traditional 5x5": ("composite_authors", "comp_traditional", ["network.depth=5", "network.width=5", "horizon=0.5"]),
    "authors composite 10x10": ("composite_authors", "comp_composite", ["horizon=0.02"]),
    "main composite, noise, ball": ("composite_main", "comp_composite", ["horizon=0.5", "projection.theta_bar=3.5"]),
    "main traditional, noise, ball": ("composite_main", "comp_traditional", ["horizon=0.5", "projection.theta_bar=3.5"]),
    "main observer": ("composite_main", "comp_observer", ["horizon=0.5"]),
    "main feedback": ("composite_main", "comp_feedback", ["horizon=0.5"]),
    "main composite, power norm": ("composite_main", "comp_composite", ["horizon=0.1", "law.gamma_norm=power"]),
    "main composite, disturbed, saturated": ("composite_main", "comp_composite",
                                             ["horizon=0.3", "disturbance.kind=sine", "disturbance.amplitude=0.5",
                                              "disturbance.u_max=20", "disturbance.uncertainty=0.2"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_kernel_equals_reference(case):
    experiment, variant, extra = CASES[case]
    cfg = cfg_of(*extra, "seed=3", experiment=experiment, variant=variant)
    p = sim.prepare(cfg)
    a, b = host.simulate_composite(p), composite.simulate(p)
    assert a.status == b.status == 0
    for name in ("traj", "sums", "counts", "x_final", "theta_final", "snap"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    for name in ("max_abs_u", "proj_steps", "rescaled_steps", "overshoot", "e_final"):
        assert getattr(a, name) == getattr(b, name), name
    assert a.extra == pytest.approx(b.extra, nan_ok=True, rel=0, abs=0)


def test_batched_is_single():
    """simulate_batch (the sweep's path) gives each seed the bits of its own run."""
    cfgs = [cfg_of("horizon=0.3", "network.depth=5", "network.width=5", f"seed={s}") for s in (0, 1)]
    assert sim.lanes(cfgs[0]) == 1
    for cfg, res in zip(cfgs, sim.simulate_batch(cfgs)):
        assert np.array_equal(res.traj, sim.simulate(cfg).traj, equal_nan=True)


# --- Gamma's invariants along whole runs ----------------------------------------------------------

def test_gamma_invariants_along_a_run():
    """Gamma symmetric to the bit, positive definite, ||Gamma|| <= c_n (the bound the law uses) <=
    kappa_0, at every step of a whole run (the paper's setup, 1.5 s); the power norm is a lower bound."""
    cfg = cfg_of("horizon=1.5", "seed=1", experiment="composite_main")
    p = sim.prepare(cfg)
    seen = []

    def watch(k, G):
        assert np.array_equal(G, G.T)
        w = np.linalg.eigvalsh(G)
        seen.append((w[0], w[-1]))
    raw = composite.simulate(p, watch)
    assert raw.status == 0 and len(seen) == p.n_steps + 1
    lo, hi = np.array(seen).T
    c = raw.traj[:, raw_col("gamma_norm")]          # on the trajectory's rows, every record_every steps
    assert np.all(lo > 0)
    assert np.all(hi[::p.record_every] <= c * (1 + 1e-13)) and np.all(c <= p.law.kappa0)
    grid = [k for k in range(p.n_steps + 1) if k % composite.lambda_every(p.n_steps) == 0 or k == p.n_steps]
    assert raw.extra["gamma_min"] == pytest.approx(lo[grid].min(), rel=1e-9)   # lambda_min on its grid, from eigvalsh
    pw = composite.simulate(sim.prepare(cfg_of("horizon=0.2", "seed=1", "law.gamma_norm=power",
                                               experiment="composite_main")), None)
    assert pw.extra["gamma_iters_max"] > 1


def raw_col(name):
    return composite.columns(4, 2).index(name)


def test_bound_is_the_norm_while_a_direction_is_unexcited():
    """c_n equals ||Gamma_n|| (eigvalsh) to rounding over the first steps."""
    cfg = cfg_of("horizon=0.5", "seed=2", "network.depth=5", "network.width=5")
    p = sim.prepare(cfg)
    tops = []
    composite.simulate(p, lambda k, G: tops.append(np.linalg.eigvalsh(G)[-1]))
    c = host.simulate_composite(p).traj[:, raw_col("gamma_norm")]
    assert np.max(np.abs(c - np.array(tops)) / c) < 1e-14


# --- the network with a bias on every layer -------------------------------------------------------

def _dense_forward(x, theta, sizes):
    """Phi by matrices (an independent formula): z_{j+1} = V_j^T (a_j, 1)."""
    a, off = np.asarray(x, float), composite.offsets(sizes)
    for j in range(len(sizes) - 1):
        V = theta[off[j]:off[j + 1]].reshape(sizes[j] + 1, sizes[j + 1])
        z = V.T @ np.append(a, 1.0)
        a = np.tanh(z) if j < len(sizes) - 2 else z
    return a


def test_jacobian_against_finite_differences():
    sizes = (4, 5, 5, 5, 2)
    rng = np.random.default_rng(0)
    theta = rng.uniform(-0.5, 0.5, composite.n_weights(sizes))
    x = rng.uniform(-1, 1, 4)
    phi, J = composite.phi_and_jacobian(x, theta, sizes, activations.CODE["tanh"])
    assert np.allclose(phi, _dense_forward(x, theta, sizes), rtol=1e-13, atol=1e-15)
    h = 1e-6
    for i in range(0, theta.size, 7):
        d = np.zeros_like(theta)
        d[i] = h
        fd = (_dense_forward(x, theta + d, sizes) - _dense_forward(x, theta - d, sizes)) / (2 * h)
        assert np.allclose(J[:, i], fd, rtol=1e-6, atol=1e-9), i


def test_testset_metric_from_its_definition():
    cfg = cfg_of("horizon=0.2", "network.depth=5", "network.width=5", "seed=4")
    res = sim.simulate(cfg)
    p = sim.prepare(cfg)
    X = problem.testset_points(cfg, 4)
    assert X.shape == (100, 4) and np.all(np.abs(X) <= 0.25)
    theta = host.simulate_composite(p).theta_final
    errs = []
    for x in X:
        f = np.empty(4)
        p.plant.f(x, f)
        errs.append(np.linalg.norm(f[2:] - _dense_forward(x, theta, tuple(int(s) for s in p.sizes))))
    assert res.metrics["testset_ferr"] == pytest.approx(np.mean(errs), rel=1e-12)


# --- refusals: one line, exit 2, nothing written --------------------------------------------------

@pytest.mark.parametrize("override, key", [
    ("network.arch=resnet", "network.arch"),
    ("law.beta0=-1", "law.beta0"),
    ("law.kf=0", "law.kf"),
    ("runner.max_gamma_mb=1", "network.width"),
    ("solver=rk4", "solver.method"),
    ("plant=paper gains.alpha=null deviation.drift_without_minv=false", "law.kind"),
    ("law.kind=bogus", "law.kind"),
    ("law.kappa0=0.5", "law.kappa0"),
    ("network.bias_every=false", "network.bias_every"),
    ("law.gamma_norm=exact", "law.gamma_norm"),
])
def test_bad_input_is_one_line(tmp_path, override, key):
    store = tmp_path / "store"
    r = invoke("run", "experiment=composite_authors", "variant=comp_composite", *override.split(), "--store", str(store))
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and key in lines[0], r.output
    assert not store.exists()


# --- the report -----------------------------------------------------------------------------------

def test_report_composite(tmp_path):
    """Table I over seeds, the paired claims and Gamma's figure from a small store; a missing arm is one line."""
    store = tmp_path / "store"
    r = invoke("run", "--multirun", "experiment=composite_main", "seed=range(0,3)", "horizon=1",
               "metrics.transient_end=0.5", "--store", store, "-q")
    assert r.exit_code == 0, r.output
    r = invoke("report", "composite", "--store", store, "--out", tmp_path / "rep")
    assert r.exit_code == 0, r.output
    text = (tmp_path / "rep" / "composite.md").read_text()
    for v in ("comp_traditional", "comp_composite", "comp_observer", "comp_feedback", "comp_frozen"):
        assert f"`{v}`" in text
    assert "the paper (one run)" in text and (tmp_path / "rep" / "composite_gamma.png").exists()
    import pandas as pd
    t1 = pd.read_csv(tmp_path / "rep" / "table1.csv").set_index("variant")
    assert t1.loc["comp_composite", "runs"] == 3
    from lbexp.store import Store
    summary = Store(store).current()[0]
    deg = [180 / math.pi * v for v in sorted(summary[summary["variant"] == "comp_composite"]["e_rms_steady"])]
    assert t1.loc["comp_composite", "e_rms_steady"] == pytest.approx(deg[1], rel=1e-5)     # the median, in degrees (CSV: 6 digits)
    paired = pd.read_csv(tmp_path / "rep" / "paired.csv")
    assert set(paired["family"]) == {"the paper's claims", "against the baselines", "does the network learn"}
    r = invoke("report", "composite", "--store", store, "--study", "nothing", "--out", tmp_path / "rep2")
    assert r.exit_code == 2 and "--study" in r.output and not (tmp_path / "rep2").exists()


def test_report_composite_table2(tmp_path):
    """Table II over seeds: each architecture's pairs, the paper's percent beside; the shapes are conf/shape's."""
    store = tmp_path / "store"
    base = ["horizon=0.3", "metrics.transient_end=0.1", "seed=range(0,3)", "--store", store, "-q"]
    assert invoke("run", "--multirun", "experiment=composite_main", *base).exit_code == 0
    r = invoke("run", "--multirun", "experiment=composite_arch", "shape=l3_n3,l4_n3", *base)
    assert r.exit_code == 0, r.output
    r = invoke("report", "composite", "--store", store, "--arch-study", "composite_arch", "--out", tmp_path / "rep")
    assert r.exit_code == 0, r.output
    import pandas as pd
    arch = pd.read_csv(tmp_path / "rep" / "arch.csv")
    assert sorted(set(zip(arch["depth"], arch["width"]))) == [(3, 3), (4, 3)]
    assert (arch["n"] == 3).all() and len(arch) == 8
    row = arch[(arch["depth"] == 4) & (arch["metric"] == "testset_ferr")].iloc[0]
    assert row["paper_pct"] == pytest.approx(55.024)
    r = invoke("report", "composite", "--store", store, "--arch-study", "nothing", "--out", tmp_path / "rep2")
    assert r.exit_code == 2 and "--arch-study" in r.output and not (tmp_path / "rep2").exists()


def test_a_study_run_again_with_another_config_is_refused_not_mispaired(tmp_path):
    store = tmp_path / "store"
    base = ["--multirun", "experiment=composite_main", "seed=range(0,2)", "horizon=0.2", "metrics.transient_end=0.1",
            "--store", store, "-q"]
    assert invoke("run", *base).exit_code == 0
    assert invoke("run", *base, "law.kf=12").exit_code == 0          # the same study, another config
    r = invoke("report", "composite", "--store", store, "--out", tmp_path / "rep")
    assert r.exit_code == 2 and "more than one run" in r.output and len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "rep").exists()


def test_plot_and_diff_of_a_second_order_plant_use_its_m_components(tmp_path):
    """The run commands' norms count each quantity's own components: a two-link run has e1, e2 beside
    x1 .. x4 (they read e3 and crashed, for every second-order plant)."""
    from lbexp.report.series import trajectory_norms
    res = sim.simulate(cfg_of("horizon=0.2", "network.depth=5", "network.width=5"))
    norms = trajectory_norms(res.trajectories)
    tr = res.trajectories
    assert np.array_equal(norms["e"], np.linalg.norm(tr[["e1", "e2"]].to_numpy(), axis=1))
    store = tmp_path / "store"
    assert invoke("run", "--multirun", "experiment=composite_main", "variant=comp_traditional,comp_composite",
                  "horizon=0.2", "metrics.transient_end=0.1", "--store", store, "-q").exit_code == 0
    from lbexp.store import Store
    rids = list(Store(store).current()[0]["run_id"])
    assert invoke("plot", *rids, "--store", store, "--out", tmp_path / "p").exit_code == 0
    r = invoke("diff", *rids, "--store", store, "--out", tmp_path / "d")
    assert r.exit_code == 0, r.output


def test_the_composite_loop_says_it_compiles_only_when_numba_has_no_cache(tmp_path, capsys):
    import importlib.util
    from types import SimpleNamespace

    from numba.core.caching import FunctionCache

    from lbexp.core.compiled import jitcache
    # a function whose source lives in tmp_path, so that numba's cache for it is there (or under
    # $NUMBA_CACHE_DIR): where numba's own cache says its index is, not a path lbexp guesses
    (tmp_path / "loopmod.py").write_text("def run():\n    pass\n")
    spec = importlib.util.spec_from_file_location("loopmod", tmp_path / "loopmod.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    fn = SimpleNamespace(overloads={}, py_func=mod.run)
    jitcache.note_compile(fn, "the composite loop", 15)
    assert capsys.readouterr().err.count("compiling the composite loop") == 1
    index = FunctionCache(mod.run)._cache_file._index_path
    os.makedirs(os.path.dirname(index), exist_ok=True)
    with open(index, "w"):
        pass
    jitcache.note_compile(fn, "the composite loop", 15)
    os.remove(index)
    fn.overloads["sig"] = object()
    jitcache.note_compile(fn, "the composite loop", 15)
    assert capsys.readouterr().err == ""
