"""lbexp against the authors' own code: traces that DNN_func.m and RDNN_func.m computed under GNU
Octave on lbexp's network.init=authors weights (tests/data/authors: the script, the traces and
their provenance). With the deviation switches on, lbexp reproduces each trace to 1e-12 relative
over the first 100 steps, the dropout arm through dropout.masks_file fed the masks Octave drew; with
them off it departs at step 1."""

import json
from pathlib import Path

import numpy as np
import pytest

from lbexp.api import compose
from lbexp.config.plant import plant_of
from lbexp.core import closed_loop, problem
from lbexp.core.compiled import host
from lbexp.core.problem import authors_stream
from lbexp.execution.simulate import prepare

DATA = Path(__file__).parent / "data" / "authors"
TRACE = np.load(DATA / "traces.npz")
STEPS = json.loads((DATA / "provenance.json").read_text())["steps"]
SHORT = [f"horizon={STEPS * 0.01:g}"]


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _run(overrides, backend):
    cfg = compose(overrides)
    p = prepare(cfg)
    return p, (host.simulate if backend == "kernel" else closed_loop.simulate)(p)


def _masks_file(tmp_path):
    path = tmp_path / "octave_masks.npz"
    np.savez(path, masks=TRACE["rdnn_masks"])
    return ["dropout.policy=file", "dropout.period=0.01", f"dropout.masks_file={path}"]


def test_authors_stream_is_matlabs_default():
    # MATLAB's rand at start-up begins 0.8147, 0.9058, 0.1270 (MT19937 seeded 5489, 53-bit doubles)
    assert np.allclose(authors_stream(0).random_sample(3), [0.8147236863931789, 0.9057919370756192,
                                                             0.1269868162935061], rtol=0, atol=1e-16)
    cfg = compose(["variant=authors_dnn"] + SHORT)
    assert np.array_equal(problem.build(cfg, plant_of(cfg)).theta0, TRACE["theta0"])
    assert np.array_equal(TRACE["theta0"], 10 * np.random.RandomState(5489).random_sample(2500))


def _compare(p, raw, arm):
    n = p.plant.n
    x = raw.traj[:, 1:1 + n]
    f, ph, u = (raw.traj[:, 1 + k * n:1 + (k + 1) * n] for k in (3, 4, 5))
    out = {"x": _rel(x, TRACE[f"{arm}_x"]), "u": _rel(u[:STEPS], TRACE[f"{arm}_u"]),
           "ftilde": _rel((f - ph)[:STEPS], TRACE[f"{arm}_ftilde"][:STEPS]),
           "theta": _rel(raw.theta_final, TRACE[f"{arm}_theta_final"])}
    return out


# The kernel's arm is slow: each 25-layer pass takes 40-80 s to compile on an empty cache. The
# kernel equals the reference bit for bit with both switches on (below, on a network that compiles
# in seconds), so the reference arm carries the reproduction in the default suite.
@pytest.mark.parametrize("backend", [pytest.param("kernel", marks=pytest.mark.slow), "reference"])
@pytest.mark.parametrize("arm", ["dnn", "rdnn"])
def test_reproduces_the_authors_trace(tmp_path, backend, arm):
    over = ["variant=authors_dnn"] if arm == "dnn" else ["variant=authors_dropout"] + _masks_file(tmp_path)
    p, raw = _run(over + SHORT, backend)
    assert raw.status == 0 and raw.traj.shape[0] == STEPS + 1
    rel = _compare(p, raw, arm)
    assert max(rel.values()) < 1e-12, rel


def test_masks_file_holds_octaves_masks(tmp_path):
    cfg = compose(["variant=authors_dropout"] + _masks_file(tmp_path) + SHORT)
    p = prepare(cfg)
    held = np.array([p.masks[p.mask_index(k)] for k in range(STEPS)])
    assert np.array_equal(held, TRACE["rdnn_masks"])


def test_authors_policy_has_the_codes_cycle():
    # the schedule RDNN_func.m makes: full network for steps 0..19, a mask at 20, 41, 62, ..., zeros between
    cfg = compose(["variant=authors_dropout"])
    p = prepare(cfg)
    kept = np.array([p.masks[p.mask_index(k)].sum() for k in range(p.n_steps)])
    assert (kept[:20] == 250).all()
    fresh = [k for k in range(200) if kept[k] == 75]
    assert fresh == list(range(20, 200, 21))
    assert all(kept[k] == 0 for k in range(20, 200) if k not in fresh)
    assert (kept[200:] == 250).all()
    assert (p.masks[:len(fresh)].sum(axis=2) == 3).all()          # 3 of 10 per hidden layer


@pytest.mark.parametrize("arm", ["dnn", "rdnn"])
def test_without_the_switches_lbexp_departs_at_step_1(tmp_path, arm):
    over = ["variant=authors_dnn"] if arm == "dnn" else ["variant=authors_dropout"] + _masks_file(tmp_path)
    off = ["deviation.xd5_dot=false", "deviation.dphi_point=false"]
    p, raw = _run(over + off + SHORT, "reference")
    x = raw.traj[:, 1:6]
    # step 0 (t = 0, where both derivatives of x_d5 vanish) agrees; step 1 (t = 0.01 s) uses the
    # derivative with its cos t, so x(t_2) is the first state to differ
    assert _rel(x[:2], TRACE[f"{arm}_x"][:2]) < 1e-15
    assert _rel(x[2], TRACE[f"{arm}_x"][2]) > 1e-9


def test_slope_point_is_the_authors_jacobian():
    # where the slope point matters (unsaturated weights, masks in force), lbexp's slope_lag gives
    # the Jacobian blockgrads_DNN.m and blockgrads_RDNN.m compute, and the true Jacobian does not
    from lbexp.core import network
    sizes = (5,) + (10,) * 25 + (5,)
    eta, theta = TRACE["small_eta"], TRACE["small_theta"]
    for arm, masks in (("dnn", np.ones((25, 10))), ("rdnn", TRACE["small_masks"])):
        octave = TRACE[f"small_{arm}_lambdas"]
        lagged = network.jacobian_kron(eta, theta, sizes, masks, 0, slope_lag=True)
        assert _rel(lagged, octave) < 1e-13
        assert _rel(network.jacobian_kron(eta, theta, sizes, masks, 0), octave) > 1e-3
        e = np.array([1.0, -2.0, 0.5, 0.25, 3.0])
        phi, g = network.grad_e_phi(eta, theta, sizes, masks, 0, e, slope_lag=True)    # the backward pass
        assert _rel(g, lagged.T @ e) < 1e-12
        assert _rel(phi, TRACE[f"small_{arm}_phi"]) < 1e-13


def test_slope_point_alone_is_invisible_at_the_authors_initialisation(tmp_path):
    # at U[0, 10) every hidden layer from the second on is saturated, so where phi' is taken does not
    # move the trajectory: the deviation is real (above) but inert in the authors' own experiment
    for over in (["variant=authors_dnn"], ["variant=authors_dropout"] + _masks_file(tmp_path)):
        _, on = _run(over + SHORT, "reference")
        _, off = _run(over + ["deviation.dphi_point=false"] + SHORT, "reference")
        assert _rel(off.traj[:, 1:6], on.traj[:, 1:6]) < 1e-12


SMALL = ["network.depth=4", "network.width=6", "network.init=normal", "network.init_std=0.3", "horizon=0.5",
         "offtraj.points=0"]


@pytest.mark.parametrize("variant", ["authors_dnn", "authors_dropout"])
def test_kernel_and_reference_agree_bit_for_bit_with_the_switches(variant):
    over = [f"variant={variant}"] + SMALL + (["dropout.period=0.03", "dropout.until=0.4"] if "drop" in variant else [])
    p, a = _run(over, "kernel")
    _, b = _run(over, "reference")
    assert p.slope_lag and p.plant.name == "five_state+xd5_dot"
    for f in ("traj", "theta_final", "x_final", "sums"):
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
    # and the slope point changes the run where the weights are not saturated
    _, c = _run(over + ["deviation.dphi_point=false"], "kernel")
    assert not np.array_equal(a.theta_final, c.theta_final)


def _bad_masks(tmp_path, name, arrays):
    path = tmp_path / f"{name}.npz"
    if arrays:
        np.savez(path, **arrays)
    else:
        path.write_text("not an npz")
    return f"dropout.masks_file={path}"


BAD = [
    (["dropout.policy=bogus"], "dropout.policy"),
    (["dropout=none", "dropout.policy=authors"], "dropout.policy"),
    (["dropout.policy=file"], "dropout.masks_file"),
    (["dropout.masks_file=/no/such.npz"], "dropout.masks_file"),
    (["dropout.policy=file", "dropout.masks_file=/no/such.npz"], "dropout.masks_file"),
    (["dropout.policy=file", ("shape", {"masks": np.ones((2, 7, 9))})], "dropout.masks_file"),
    (["dropout.policy=file", ("values", {"masks": np.full((2, 7, 10), 0.5)})], "dropout.masks_file"),
    (["dropout.policy=file", ("name", {"other": np.ones(2)})], "dropout.masks_file"),
    (["dropout.policy=file", ("junk", {})], "dropout.masks_file"),
    (["dropout.policy=authors", "dropout.period=1e-4"], "dropout.period"),
    (["deviation.xd5_dot=true"], "deviation.xd5_dot"),
    (["plant=five_state", "deviation.xd1_dot_sign=true"], "deviation.xd1_dot_sign"),
    (["network.depth=1", "deviation.dphi_point=true"], "deviation.dphi_point"),
    (["network.init_low=0.0", "network.init_high=1.0"], "network.init_low"),
    (["network.init=uniform", "network.init_low=0.0"], "network.init_high"),
    (["network.init=uniform", "network.init_low=2.0", "network.init_high=1.0"], "network.init_high"),
    (["network.init=authors", "seed=4294967296"], "seed"),
]


@pytest.mark.parametrize("over, key", BAD)
def test_a_bad_policy_masks_file_or_switch_is_one_line_naming_the_key(tmp_path, over, key):
    from lbexp.errors import UserError
    over = [o if isinstance(o, str) else _bad_masks(tmp_path, *o) for o in over]
    with pytest.raises(UserError) as exc:
        compose(over + ["horizon=0.01"])
    assert exc.value.key == key and "\n" not in str(exc.value)
