"""The seed-batched kernel: each lane gives the single-seed kernel's bits for its seed
(numpy.array_equal on every field of the result), whatever the other lanes do."""

import numpy as np
import pytest

from lbexp.api import compose
from lbexp.config.plant import plant_of
from lbexp.core import closed_loop, problem
from lbexp.core.compiled import host, target
from lbexp.errors import UserError

FIELDS = ("status", "stop_step", "sums", "counts", "max_abs_u", "proj_steps", "rescaled_steps", "overshoot",
          "rhs_evals", "x_final", "theta_final", "e_final", "traj", "snap", "sat_sum", "sat_steps")
SHORT = ["network.init_std=0.316", "horizon=0.04", "solver.dt=1e-3", "dropout.period=0.01", "dropout.until=0.03",
         "gains.gamma_switch=[0.02]", "metrics.transient_end=0.02", "offtraj.points=0"]
B = 4


def _problems(overrides, seeds=range(B)):
    out = []
    for s in seeds:
        cfg = compose(list(overrides) + [f"seed={s}"])
        out.append(problem.build(cfg, plant_of(cfg)))
    return out


def _same_as_single(ps, lanes=B):
    got = host.simulate_batch(ps, lanes)
    assert len(got) == len(ps)
    for p, r in zip(ps, got):
        one = host.simulate(p)
        for f in FIELDS:
            assert np.array_equal(getattr(r, f), getattr(one, f), equal_nan=True), f
    return got


# every activation, both solvers, masks on and off in CI; the rest of the cross product is slow
# (each activation is a compilation on an empty cache)
IN_CI = {("tanh", "rk4", True), ("sigmoid", "euler", False), ("softplus", "rk4", True), ("swish", "euler", True)}
CASES = [pytest.param(a, m, k, marks=() if (a, m, k) in IN_CI else pytest.mark.slow)
         for a in ("tanh", "sigmoid", "softplus", "swish") for m in ("rk4", "euler") for k in (True, False)]


@pytest.mark.parametrize("act, method, masks", CASES)
def test_every_lane_is_the_single_seed_run(act, method, masks):
    # the networks of tests/test_plants.py, whose single-seed passes it compiles anyway
    from tests.test_plants import _net
    extra = [f"solver={method}", f"network.activation={act}"] + _net("paper", act)
    base = SHORT + ["dropout.keep=3"] if masks else [o for o in SHORT if not o.startswith("dropout.")] + ["dropout=none"]
    _same_as_single(_problems(base + extra))


@pytest.mark.parametrize("plant", ["paper", "second", "five_state"])
def test_every_built_in_plant(plant):
    # the paper's network for the paper's plant; a small one for the others (each plant at the
    # paper's size is two more kernels to compile, single-seed and batched)
    from tests.test_plants import _net
    _same_as_single(_problems(SHORT + [f"plant={plant}"] + _net(plant, "tanh")))


def test_the_paper_network_with_its_projection_acting_in_some_lanes_and_not_others():
    # margin 6: the projection starts acting at a different step in each lane, and the radii
    # (margin x ||theta_hat(0)||) differ between the lanes
    ps = _problems(SHORT + ["horizon=0.1", "projection.margin=6", "dropout.until=0.05", "gains.gamma_switch=[0.05]",
                            "metrics.transient_end=0.05"])
    assert len({p.theta_bar for p in ps}) == B
    got = _same_as_single(ps)
    steps = [r.proj_steps for r in got]
    assert len(set(steps)) > 1 and min(steps) > 0


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_the_update_fused_into_the_backward_pass_is_the_separate_passes_bit_for_bit(method, monkeypatch):
    # host.FUSE off: every stage's weights by their own passes (lanes.rk4_stage, rk4_final,
    # euler_step) and ||theta_hat||^2 summed at every step; on: written in the backward pass where
    # the projection cannot act, the norm summed only where a bound cannot decide. Margin 6: the
    # projection starts acting partway, so both kinds of stage and both kinds of norm occur
    ps = _problems(SHORT + ["horizon=0.1", "projection.margin=6", "dropout.until=0.05", "gains.gamma_switch=[0.05]",
                            "metrics.transient_end=0.05", f"solver={method}"])
    fused = host.simulate_batch(ps, B)
    monkeypatch.setattr(host, "FUSE", False)
    separate = host.simulate_batch(ps, B)
    assert max(r.proj_steps for r in fused) > 0 and min(r.proj_steps for r in fused) < ps[0].n_steps
    for a, b in zip(fused, separate):
        for f in FIELDS:
            assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f


def test_a_lane_that_diverges_stops_at_its_own_step_and_leaves_the_others_alone():
    ps = _problems(["horizon=0.8", "solver=euler", "solver.dt=0.05", "record.interval=0.05", "dropout.period=0.1",
                    "offtraj.points=0", "projection=none", "solver.max_state=40"])
    got = _same_as_single(ps)
    status = [r.status for r in got]
    assert closed_loop.DIVERGED in status and closed_loop.OK in status
    stops = {r.stop_step for r in got if r.status == closed_loop.DIVERGED}
    assert len(stops) > 1                      # each at its own step


def test_a_batch_with_fewer_seeds_than_lanes():
    got = _same_as_single(_problems(SHORT, seeds=[3, 5]))
    assert len(got) == 2


# 8 is AVX-512's width; each lane count is a loop compiled afresh (15 s on an empty cache)
@pytest.mark.slow
@pytest.mark.parametrize("lanes", [2, 8])
def test_other_lane_counts(lanes):
    _same_as_single(_problems(SHORT, seeds=range(lanes)), lanes)


def test_a_user_plant_on_the_hosts_lanes():
    # in the default run (issue 24: a batched xd_dot bound to xd went unnoticed while only slow tests
    # ran this path): a small network keeps the compilation short, every lane of the host's width
    lanes = target.cpu_target()[1] // 64
    small = ["network.depth=1", "network.width=3", "dropout.keep=2", "plant.name=custom",
             "plant.target=tests.user_plants:pendulum"]
    got = _same_as_single(_problems(SHORT + small, seeds=range(lanes)), lanes)
    assert len({float(r.e_final) for r in got}) == lanes          # the lanes are different runs


@pytest.mark.slow      # 25 s on an empty cache: the batched loop generated for the plant compiles
def test_a_user_plant_by_target():
    _same_as_single(_problems(SHORT + ["plant.name=custom", "plant.target=tests.user_plants:pendulum"]))


@pytest.mark.slow      # 30 s: a loop for a plant without a source file is compiled in each process
def test_a_user_plant_built_in_python():
    import dataclasses

    from tests import user_plants
    ps = _problems(SHORT + ["plant.name=custom", "plant.target=tests.user_plants:pendulum"])
    plant = dataclasses.replace(ps[0].plant, name="pendulum, built in Python", f=user_plants._f)
    _same_as_single([dataclasses.replace(p, plant=plant) for p in ps])


def test_a_batch_refuses_problems_that_differ_in_more_than_their_seed():
    a = _problems(SHORT, seeds=[0])[0]
    b = _problems(SHORT + ["gains.ke=3"], seeds=[1])[0]
    with pytest.raises(ValueError, match="more than their seed"):
        host.simulate_batch([a, b], B)


def test_wall_is_shared_between_the_seeds_of_a_batch():
    got = host.simulate_batch(_problems(SHORT, seeds=[0, 1, 2]), B)
    assert len({r.wall_s for r in got}) == 1 and got[0].wall_s > 0


def test_auto_is_the_host_vector_width():
    from lbexp.execution.simulate import lanes
    assert lanes(compose([])) == target.cpu_target()[1] // 64
    assert lanes(compose(["solver.batch=1"])) == 1
    assert lanes(compose(["solver.backend=reference"])) == 1


def test_solver_batch_is_checked():
    from lbexp.config.validate import validate
    with pytest.raises(UserError, match="solver.batch"):
        validate(compose(["solver.batch=3"]))
