"""network.arch in the compiled kernel: the composed pass (compiled/composed.py) against the
reference (core/resnet.py) bit for bit, whole runs, for every arch, with dropout, bias, RK4, the
projection and the transposed gradient; and the config's refusals."""

import numpy as np
import pytest

from lbexp.api import compose
from lbexp.core import closed_loop, metrics
from lbexp.core.compiled import host
from lbexp.execution.simulate import prepare

from .helpers import invoke

SHORT = ["horizon=0.3", "record.interval=0.01", "offtraj.points=0"]


def _both(overrides):
    p = prepare(compose(overrides))
    return p, host.simulate(p), closed_loop.simulate(p)


@pytest.mark.parametrize("variant", ["resnet_res", "resnet_chain", "resnet_mono"])
@pytest.mark.parametrize("extra", [
    [],
    ["deviation.grad_transposed=false", "network.bias=true", "network.blocks=3", "network.depth=2", "network.width=5",
     "dropout=paper", "dropout.period=0.05", "dropout.until=0.2", "dropout.keep=3", "solver=rk4", "solver.dt=0.005",
     "projection=ball", "projection.margin=1.05", "network.activation=sigmoid"],
])
def test_composed_kernel_equals_reference_bit_for_bit(variant, extra):
    p, a, b = _both([f"variant={variant}"] + SHORT + extra)
    assert a.status == b.status == 0
    assert np.array_equal(a.traj, b.traj, equal_nan=True)
    assert np.array_equal(a.theta_final, b.theta_final)
    assert np.array_equal(a.snap, b.snap, equal_nan=True)
    assert (a.sat_sum, a.sat_steps, a.proj_steps, a.rescaled_steps) == (b.sat_sum, b.sat_steps, b.proj_steps, b.rescaled_steps)
    ma, mb = (metrics.summarize(r, p.plant.n, p.dt, 0.01) for r in (a, b))
    for k in set(ma) - {"wall_s"}:
        assert ma[k] == mb[k] or (np.isnan(ma[k]) and np.isnan(mb[k])), k
    if "dropout=paper" in extra:
        assert p.masks.shape[1] == 3 * 2 and len(np.unique(p.sched)) > 1


def test_dense_with_the_transposed_gradient_runs_the_composed_pass_bit_for_bit():
    # a small network: the composed pass compiles its block's dense pass again for the views it passes,
    # which for the paper's network takes half a minute
    over = ["horizon=0.05", "solver.dt=1e-3", "network.depth=2", "network.width=4", "dropout.keep=2",
            "network.init_std=0.316", "deviation.grad_transposed=true", "offtraj.points=0", "dropout.until=0.02",
            "dropout.period=0.01", "gains.gamma_switch=[0.02]"]
    p, a, b = _both(over)
    assert host.composed(p)
    assert np.array_equal(a.traj, b.traj, equal_nan=True) and np.array_equal(a.theta_final, b.theta_final)
    _, c, _ = _both([o for o in over if not o.startswith("deviation.")])
    assert not np.array_equal(a.theta_final, c.theta_final)     # the deviation moves the weights


def test_every_arch_of_a_seed_starts_from_the_same_draw():
    th = [prepare(compose([f"variant={v}", "seed=3"] + SHORT)).theta0 for v in ("resnet_res", "resnet_chain", "resnet_mono",
                                                                               "resnet_frozen")]
    assert all(np.array_equal(th[0], t) for t in th[1:]) and len(th[0]) == 10 * 200


def test_dense_run_ids_are_unchanged_by_the_new_keys():
    from lbexp.record import identity
    a = compose(["seed=1"])
    b = compose(["seed=1", "network.arch=dense", "network.blocks=1", "deviation.grad_transposed=false"])
    assert identity.run_id(a) == identity.run_id(b)
    assert identity.run_id(compose(["seed=1", "network.arch=chain"])) != identity.run_id(a)


@pytest.mark.parametrize("override, key", [
    (["network.blocks=0", "variant=resnet_res"], "network.blocks"),
    (["network.arch=wide", "variant=resnet_res"], "network.arch"),
    (["network.arch=resnet", "plant=two_link", "gains.alpha=1.0"], "network.arch"),
    (["network.blocks=3"], "network.blocks"),
])
def test_bad_arch_input_is_one_line_exit_2_and_nothing_written(tmp_path, override, key):
    store = tmp_path / "store"
    r = invoke("run", *override, "horizon=0.01", "--store", str(store))
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.strip().splitlines() if ln]
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in r.output, r.output
    assert not store.exists() or not any(store.rglob("*.parquet"))


@pytest.mark.parametrize("over", [["variant=resnet_res", "projection=sigma", "projection.sigma=0.5", "horizon=0.5"],
                                  ["projection=sigma", "horizon=0.05", "solver.dt=1e-3", "offtraj.points=0",
                                   "dropout.until=0.02", "dropout.period=0.01", "gains.gamma_switch=[0.02]"]])
def test_sigma_modification_kernel_equals_reference_and_pulls_the_weights_in(over):
    p, a, b = _both(over)
    assert a.status == b.status == 0 and p.sigma > 0 and np.isinf(p.theta_bar)
    assert np.array_equal(a.traj, b.traj, equal_nan=True) and np.array_equal(a.theta_final, b.theta_final)
    free = [o for o in over if "sigma" not in o] + ["projection=none"]
    _, c, _ = _both(free)
    assert np.linalg.norm(a.theta_final) < np.linalg.norm(c.theta_final)   # the leakage term shrinks theta_hat


def test_sigma_modification_is_the_update_law_written_out():
    # one Euler step of theta: theta + dt Gamma (Phi'^T e - sigma theta), from the reference's pieces
    from lbexp.core import resnet
    p = prepare(compose(["variant=resnet_res", "projection=sigma", "projection.sigma=0.7", "horizon=0.01",
                         "deviation.grad_transposed=false"]))
    raw = closed_loop.simulate(p)
    xd = np.empty(10)
    p.plant.xd(0.0, xd)
    e = p.x0 - xd
    _, g = resnet.grad_e_phi(p.x0, p.theta0, p.sizes, p.blocks, p.arch, p.masks[-1], p.act_code, 5.0 * e, p.bias)
    np.testing.assert_allclose(raw.theta_final, p.theta0 + 0.01 * (g - 5.0 * 0.7 * p.theta0), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("override, key", [
    (["projection=sigma", "projection.sigma=-0.1"], "projection.sigma"),
    (["projection=sigma", "projection.margin=2.0"], "projection.margin"),
    (["projection.kind=sigma"], "projection.margin"),
    (["projection.sigma=1.0"], "projection.sigma"),
])
def test_bad_sigma_input_is_one_line_exit_2_and_nothing_written(tmp_path, override, key):
    test_bad_arch_input_is_one_line_exit_2_and_nothing_written(tmp_path, override, key)


@pytest.mark.parametrize("arch", ["resnet", "mono", "chain"])
@pytest.mark.parametrize("bias", [False, True])
def test_the_off_trajectory_error_of_a_composed_network_is_its_definition(arch, bias):
    """issue 46: every composed test set offtraj.points=0, so a planted bug in the batched forward that
    offtraj_rms uses (core/resnet.phi_batch) survived. Per point: Phi(x, I, theta) of the composed
    network, block by block with no masks (resnet.phi), and offtraj's RMS and max of ||f(x) - Phi||."""
    from lbexp.core import network, offtraj, plants, resnet
    rng = np.random.default_rng(3)
    n, blocks = 3, 3
    sizes = network.layer_sizes(n, n, 2, 4, bias)
    theta = rng.normal(0, 0.5, resnet.n_weights(sizes, blocks))
    X = rng.uniform(-2, 2, (12, n))
    a = resnet.ARCHS.index(arch)
    ones = np.ones((blocks * 2, 4))
    want = np.array([resnet.phi(x, theta, sizes, blocks, a, ones, 0, bias) for x in X])
    got = resnet.phi_batch(X, theta, sizes, blocks, a, 0, bias)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    plant = plants.get("paper")
    F = np.zeros_like(X)
    for x, out in zip(X, F):
        plant.f(x, out)
    err = np.linalg.norm(F - want, axis=1)
    rms, mx = offtraj.offtraj(plant, theta, sizes, 0, bias, X, blocks=blocks, arch=a)
    assert rms == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=1e-12) and mx == pytest.approx(err.max(), rel=1e-12)


def test_a_composed_run_from_its_saved_init_file_is_the_run_that_drew_it(tmp_path):
    """network.init_file for a composed network (config/inputs.py, init_names): theta_hat(0) saved
    block by block (B0_V0 .. B2_V2) and read back gives the drawn run's bits; a dense layout, a
    missing block and a wrong shape are refused in one line naming the key."""
    from lbexp.config.inputs import init_arrays
    from lbexp.core import network
    over = ["variant=resnet_res", "network.blocks=3", "network.depth=2", "network.width=5", "seed=4"] + SHORT
    cfg = compose(over)
    drawn = prepare(cfg)
    sizes = network.layer_sizes(drawn.plant.n, drawn.plant.m, 2, 5, cfg.network.bias)
    arrays = init_arrays(drawn.theta0, sizes, 3)
    assert list(arrays) == [f"B{p}_V{j}" for p in range(3) for j in range(3)]
    assert all(arrays[f"B{p}_V{j}"].shape == (sizes[j], sizes[j + 1]) for p in range(3) for j in range(3))
    f = tmp_path / "theta0.npz"
    np.savez(f, **arrays)
    # the variant's draw (network.init uniform, its bounds) is what the file replaces: set back
    over_file = over + ["network.init=normal", "network.init_low=null", "network.init_high=null"]
    loaded = prepare(compose(over_file + [f"network.init_file={f}"]))
    assert np.array_equal(loaded.theta0, drawn.theta0)
    a, b = host.simulate(drawn), host.simulate(loaded)
    assert a.status == b.status == 0
    assert np.array_equal(a.traj, b.traj, equal_nan=True) and np.array_equal(a.theta_final, b.theta_final)

    bad = {"dense.npz": {f"V{j}": arrays[f"B0_V{j}"] for j in range(3)},
           "two_blocks.npz": {k: v for k, v in arrays.items() if not k.startswith("B2_")},
           "shape.npz": {**arrays, "B1_V1": np.zeros((5, 4))}}
    for name, content in bad.items():
        path = tmp_path / name
        np.savez(path, **content)
        store = tmp_path / f"store_{name}"
        r = invoke("run", *over_file, f"network.init_file={path}", "--store", str(store))
        lines = [ln for ln in r.output.strip().splitlines() if ln]
        assert r.exit_code == 2 and len(lines) == 1 and "network.init_file" in lines[0], (name, r.output)
        assert ("B2_V0" if name == "two_blocks.npz" else "B0_V0" if name == "dense.npz" else "B1_V1") in lines[0]
        assert not store.exists()
