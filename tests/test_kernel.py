"""The compiled kernel against the numpy reference: the same operations in the same order, so the
same bits (numpy.array_equal), where the dynamics are well-conditioned and beyond."""

import numpy as np
import pytest

from lbexp.api import compose
from lbexp.config.plant import plant_of
from lbexp.core import closed_loop, metrics, problem
from lbexp.core.compiled import host

WELL = ["network.init_std=0.316", "horizon=0.1", "solver.dt=1e-3", "dropout.period=0.01", "dropout.until=0.05",
        "gains.gamma_switch=[0.05]", "metrics.transient_end=0.05"]


def _both(overrides):
    cfg = compose(overrides)
    p = problem.build(cfg, plant_of(cfg))
    return p, host.simulate(p), closed_loop.simulate(p)


@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize("extra", [[], ["dropout.period=0.01", "dropout=none", "gains=constant"], ["projection.margin=1.0"],
                                   ["network.activation=sigmoid", "network.depth=3", "network.width=6",
                                    "dropout.keep=2", "network.bias=false"]])
def test_kernel_matches_reference(method, extra):
    base = [o for o in WELL if not (o.startswith(("dropout.", "gains.")) and "dropout=none" in extra)]
    p, a, b = _both(base + [f"solver={method}"] + [o for o in extra if o != "dropout.period=0.01"])
    assert a.status == b.status == 0
    assert np.array_equal(a.traj, b.traj, equal_nan=True)          # the same operations in the same order
    assert np.array_equal(a.theta_final, b.theta_final)
    ma, mb = (metrics.summarize(r, p.plant.n, p.dt, 0.01) for r in (a, b))
    for k in ("e_rms", "ferr_rms", "u_rms", "u_paper", "u_max", "proj_active_share", "proj_rescaled_share", "proj_overshoot",
              "e_final"):
        assert ma[k] == mb[k], k


def test_projection_is_exercised_and_matches():
    p, a, b = _both(WELL + ["projection.margin=1.0"])
    assert a.proj_steps > 0 and a.proj_steps == b.proj_steps


def test_divergence_is_a_status_not_an_exception():
    # without the projection: the discrete one keeps theta_hat bounded, which can keep such a run alive
    p, a, b = _both(["horizon=1", "solver=euler", "solver.dt=0.05", "record.interval=0.05", "dropout.period=0.1",
                     "solver.max_state=20", "offtraj.points=0", "projection=none"])
    assert a.status == closed_loop.DIVERGED == b.status
    assert a.stop_step == b.stop_step and 0 < a.stop_step <= p.n_steps


def test_one_compiled_loop_serves_every_shape():
    # the network pass is called through its address, so a new shape compiles only that pass
    from lbexp.core.compiled import jitcache
    tiny = ["horizon=0.01", "solver.dt=1e-3", "offtraj.points=0", "network.depth=1", "dropout=none", "gains=constant"]
    addrs = set()
    for width in (2, 3):
        p, a, b = _both(tiny + [f"network.width={width}"])
        assert np.array_equal(a.traj, b.traj, equal_nan=True)          # the same operations in the same order
        addrs.add(jitcache.net_address(p.sizes, p.act_code))
    assert len(addrs) == 2
    assert len(jitcache.loop().simulate_builtin.overloads) == 1


def test_e_final_is_summed_in_index_order_by_both():
    # e_final = sqrt(sum_i (x_i(T) - x_d,i(T))^2) summed i = 1..n in order: part of the bit contract
    # (np.linalg.norm's BLAS order broke it once); the cases include some where another order differs
    import math
    sensitive = 0
    for seed in range(12):
        p, a, b = _both(["plant=five_state", "network.init_std=0.316", "horizon=0.02", "solver.dt=1e-3",
                         "dropout=none", "gains=constant", f"seed={seed}", "offtraj.points=0"])
        xd = np.empty(5)
        p.plant.xd(p.n_steps * p.dt, xd)
        d = a.x_final - xd
        fwd = rev = 0.0
        for i in range(5):
            fwd += d[i] * d[i]
            rev += d[4 - i] * d[4 - i]
        assert a.e_final == b.e_final == math.sqrt(fwd)
        sensitive += math.sqrt(rev) != math.sqrt(fwd)
    assert sensitive > 0


def test_a_transient_of_zero_makes_the_whole_run_steady():
    # metrics.transient_end=0 passes validation; it once failed every run in problem.build (0 steps)
    p, a, b = _both(WELL + ["metrics.transient_end=0"])
    assert p.transient_steps == 0 and a.status == b.status == 0
    m = metrics.summarize(a, p.plant.n, p.dt, 0.01)
    assert np.isnan(m["e_rms_transient"]) and m["e_rms_steady"] == m["e_rms"]
