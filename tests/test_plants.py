"""Every plant and activation: composes, runs through the CLI, kernel = reference; user plants; off-trajectory metric."""

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lbexp.api import compose, simulate
from lbexp.cli import app
from lbexp.config.plant import plant_of
from lbexp.core import activations, closed_loop, plants, problem
from lbexp.core.compiled import host
from lbexp.core.offtraj import _f_rows, offtraj

R = CliRunner()
# Well-conditioned: small weights and a small learning gain. At Gamma = 100 the unbounded activations
# (softplus, and swish on the second plant) blow up within milliseconds at any step, in both codes.
WELL = ["network.init_std=0.316", "horizon=0.1", "solver.dt=1e-3", "dropout.period=0.01", "dropout.until=0.05",
        "gains.gamma=[1.0,0.4]", "gains.gamma_switch=[0.05]", "metrics.transient_end=0.05", "offtraj.points=20"]
README = Path(__file__).resolve().parents[1] / "README.md"


# Every plant with tanh, every activation on the paper's plant: each (shape, activation) is a
# kernel compiled afresh on a clean machine, and the activations' arithmetic is checked bit for
# bit on every shape class in test_codegen.py. The full cross is marked slow. Every pair but the
# paper's plant with tanh runs on a smaller network (SMALL, which tests/test_batch.py shares): at the
# paper's size each cost 5-19 s of compilation on an empty cache, and the shape is not what they test.
PAIRS = [(p, "tanh") for p in plants.BUILTIN] + [("paper", a) for a in activations.NAMES[1:]]
CROSS = [pytest.param(p, a, marks=pytest.mark.slow) for p in plants.BUILTIN[1:] for a in activations.NAMES[1:]]
SMALL = ["network.depth=3", "network.width=6"]


def _net(plant, activation):
    """The paper's network for the paper's plant with tanh, SMALL for every other pair: each other
    plant at the paper's size would be one more kernel of 7 hidden layers to compile (5-10 s on an
    empty cache), and the network's size is not what these tests test."""
    return [] if (plant, activation) == ("paper", "tanh") else SMALL


def _plant(name):
    """plant=NAME, and the filtered error's gain a second-order plant needs."""
    return [f"plant={name}"] + (["gains.alpha=5"] if name in plants.SECOND_ORDER else [])


@pytest.mark.parametrize("plant, activation", PAIRS + CROSS)
def test_kernel_matches_reference_for_every_plant_and_activation(plant, activation):
    cfg = compose(WELL + _plant(plant) + [f"network.activation={activation}"] + _net(plant, activation))
    p = problem.build(cfg, plant_of(cfg))
    a, b = host.simulate(p), closed_loop.simulate(p)
    assert a.status == b.status == 0
    assert np.array_equal(a.traj, b.traj, equal_nan=True)          # the same operations in the same order
    assert np.array_equal(a.theta_final, b.theta_final)


@pytest.mark.parametrize("plant, activation", PAIRS + CROSS)
def test_every_plant_and_activation_runs_through_the_cli(tmp_path, plant, activation):
    r = R.invoke(app, ["run", *WELL, *_plant(plant), f"network.activation={activation}", *_net(plant, activation),
                       "--store", str(tmp_path / "runs")])
    assert r.exit_code == 0 and "status  ok" in r.output, r.output


@pytest.mark.parametrize("init", ["normal", "uniform"])
def test_initial_weight_distributions(init):
    cfg = compose(WELL + [f"network.init={init}", "network.init_std=2.0"])
    th = problem.build(cfg, plant_of(cfg)).theta0
    assert len(th) == 670
    assert abs(th.std() - 2.0) < 0.15 and abs(th.mean()) < 0.25
    if init == "uniform":
        assert np.max(np.abs(th)) <= 2.0 * math.sqrt(3.0)


@pytest.mark.parametrize("plant", ["second", "five_state"])
def test_ablations_run_on_other_plants(tmp_path, plant):
    r = R.invoke(app, ["run", "-m", "experiment=ablate_keep", f"plant={plant}", "dropout.keep=2,4", "seed=0",
                       "horizon=0.2", "solver.dt=1e-3", "offtraj.points=0", "runner.executor=serial",
                       "--store", str(tmp_path / "runs"), "-q"])
    assert r.exit_code == 0 and "2 ok" in r.output, r.output


def test_plant_derivatives_are_consistent():
    """xd_dot is the derivative of xd for every built-in plant (central differences)."""
    for name in plants.BUILTIN:
        p = plants.get(name)
        a, b, d = np.empty(p.n), np.empty(p.n), np.empty(p.n)
        for t in np.linspace(0.1, 9.9, 23):
            h = 1e-6
            p.xd(t + h, a)
            p.xd(t - h, b)
            p.xd_dot(t, d)
            np.testing.assert_allclose((a - b) / (2 * h), d, rtol=1e-6, atol=1e-7, err_msg=name)


def test_offtraj_matches_a_direct_numpy_evaluation():
    cfg = compose(["network.depth=2", "network.width=3", "network.init_std=0.5", "horizon=0.01", "solver.dt=1e-3",
                   "dropout.keep=2", "dropout.period=0.005", "dropout.until=0.005", "gains.gamma_switch=[0.005]",
                   "metrics.transient_end=0.005", "offtraj.points=7", "record.interval=1e-3"])
    p = problem.build(cfg, plant_of(cfg))
    theta = np.random.default_rng(1).normal(0, 0.5, p.theta0.shape)
    X = problem.offtraj_points(cfg, p.plant, 7, 1.0)
    # by hand: V0 (4x3), V1 (3x3), V2 (3x3), tanh, bias on the input only
    V0, V1, V2 = theta[:12].reshape(4, 3), theta[12:21].reshape(3, 3), theta[21:].reshape(3, 3)
    errs = []
    for x in X:
        phi = V2.T @ np.tanh(V1.T @ np.tanh(V0.T @ np.append(x, 1.0)))
        x1, x2, x3 = x
        f = np.array([x1 * x2 ** 2 * math.tanh(x2) + math.sin(x1) ** 2,
                      math.cos(x1 + x2 + x3) ** 3 - math.exp(x2) ** 2 + x1 * x2,
                      x3 ** 2 * math.log(1 + abs(x1 - x2))])
        errs.append(np.linalg.norm(f - phi))
    rms, mx = offtraj(p.plant, theta, tuple(int(s) for s in p.sizes), p.act_code, p.bias, X)
    assert rms == pytest.approx(math.sqrt(np.mean(np.square(errs))), rel=1e-12)
    assert mx == pytest.approx(max(errs), rel=1e-12)
    # the points lie within offtraj.radius of the desired trajectory, and come from their own stream
    assert np.array_equal(X, problem.offtraj_points(cfg, p.plant, 7, 1.0))
    assert simulate(cfg).metrics["offtraj_rms"] > 0


def sum_in_order(v):
    s = 0.0
    for x in v:
        s += x
    return s


@pytest.mark.parametrize("plant", plants.BUILTIN)
def test_compiled_point_loops_equal_the_plant_called_point_by_point(plant):
    # offtraj_points and offtraj loop over the points in compiled code for built-in plants; a user
    # plant takes the Python loop. Both must give the same bits.
    cfg = compose(_plant(plant) + ["seed=3"])
    pl = plant_of(cfg)
    X = problem.offtraj_points(cfg, pl, 50, 1.0)
    rng = np.random.default_rng(np.random.SeedSequence(3).spawn(3)[problem.STREAM_OFFTRAJ])
    ts, d = rng.uniform(0.0, cfg.horizon, 50), rng.normal(size=(50, pl.n))
    # the definition in lbexp's order (core/sums.py): each direction's squares summed in index order,
    # each radius by libm's pow
    d /= np.array([[math.sqrt(sum_in_order(row * row))] for row in d])
    r = np.array([math.pow(u, 1.0 / pl.n) for u in rng.uniform(size=50)])
    xd, F, G = np.empty(pl.n), np.empty_like(X), np.empty_like(X)
    for i in range(50):
        pl.xd(ts[i], xd)
        assert np.array_equal(X[i], xd + r[i] * d[i])
        pl.f(X[i], F[i])
    _f_rows(plants.code(pl), X, G)
    assert np.array_equal(F, G)


def test_readme_user_plant_example_runs(tmp_path):
    text = (README.parent / "docs" / "configuration.md").read_text()
    code = re.search(r"Save this as `my_plant.py`.*?```python\n(.*?)```", text, re.S).group(1)
    cmd = re.search(r"then `lbexp run (plant.name=custom [^`]*)`", text).group(1).split()
    (tmp_path / "my_plant.py").write_text(code)
    exe = Path(sys.executable).with_name("lbexp")
    base = [str(exe)] if exe.exists() else [sys.executable, "-m", "lbexp"]
    out = subprocess.run(base + ["run", *cmd, "solver.dt=1e-3", "--store", "runs"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "status  ok" in out.stdout
    bad = subprocess.run(base + ["run", "plant.name=custom", "plant.target=no_such_plant", "--store", "runs"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert bad.returncode == 2 and "plant.target" in bad.stderr and bad.stderr.count("\n") == 1


def test_a_plant_built_in_python_runs_on_the_uncached_path():
    """A Plant with no plant.target (built in a notebook, say) cannot have a generated module; its
    functions are compiled in-process, run in the shared user loop, and still equal the reference."""
    import dataclasses

    from tests import user_plants
    cfg = compose(WELL + ["plant.name=custom", "plant.target=tests.user_plants:pendulum"])
    p = problem.build(cfg, plant_of(cfg))
    p = dataclasses.replace(p, plant=dataclasses.replace(p.plant, name="pendulum, built in Python", f=user_plants._f))
    a, b = host.simulate(p), closed_loop.simulate(p)
    assert a.status == b.status == 0
    assert np.array_equal(a.traj, b.traj, equal_nan=True)          # the same operations in the same order
    assert np.array_equal(a.theta_final, b.theta_final)
