"""lbexp against the ResNet code (patilomkarsudhir/Lyapunov-based-ResNet-Adaptive-Control): traces
its DNNSim.m computed under GNU Octave for 100 Euler steps on lbexp's resnet_res seed-0 weights and
x(0), and on those weights times 0.1 (tests/data/resnet: the driver, the traces and their
provenance). With the code's transposed gradient (deviation.grad_transposed) lbexp reproduces each
architecture to 1e-12 relative over the 100 steps, by the kernel and by the reference, where the
run stays far from divergence (the small weights); the seed-0 runs agree to 1e-12 as long as the
dynamics do not amplify rounding: all 100 steps for Ful and Mono, and the first 60 for Res, whose
run heads for divergence (its difference grows from 1e-16 at step 60 to 1e-8 at step 100). With
the true gradient lbexp departs from the code."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from lbexp.api import compose
from lbexp.core import closed_loop
from lbexp.core.compiled import host
from lbexp.execution.simulate import prepare

DATA = Path(__file__).parent / "data" / "resnet"
TRACE = np.load(DATA / "traces.npz")
STEPS = json.loads((DATA / "provenance.json").read_text())["steps"]
ARCH = {"Res": "resnet_res", "Ful": "resnet_chain", "Mono": "resnet_mono"}


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _run(variant, backend, extra=(), scale=1.0, steps=STEPS):
    p = prepare(compose([f"variant={variant}", f"horizon={steps * 0.01:g}", *extra]))
    if scale != 1.0:
        p = dataclasses.replace(p, theta0=scale * p.theta0)        # as make_traces.py scales them
    return p, (host.simulate if backend == "kernel" else closed_loop.simulate)(p)


def _errors(p, raw, arch, tag="", steps=STEPS):
    n = p.plant.n
    x = raw.traj[:, 1:1 + n]
    f, ph, u = (raw.traj[:, 1 + k * n:1 + (k + 1) * n] for k in (3, 4, 5))
    out = {"x": _rel(x, TRACE[f"{tag}{arch}_x"][:steps + 1]), "u": _rel(u[:steps], TRACE[f"{tag}{arch}_u"][:steps]),
           "ftilde": _rel((f - ph)[:steps], TRACE[f"{tag}{arch}_ftilde"][:steps])}
    if steps == STEPS:
        out["theta"] = _rel(raw.theta_final, TRACE[f"{tag}{arch}_theta_final"])
    return out


def test_the_traces_start_from_lbexps_draw():
    p, _ = _run("resnet_res", "reference")
    assert np.array_equal(p.theta0, TRACE["theta0"]) and np.array_equal(p.x0, TRACE["x0"])


@pytest.mark.parametrize("backend", ["kernel", "reference"])
@pytest.mark.parametrize("arch", sorted(ARCH))
def test_lbexp_reproduces_the_codes_trace_on_small_weights(arch, backend):
    p, raw = _run(ARCH[arch], backend, scale=0.1)
    assert raw.status == 0
    err = _errors(p, raw, arch, "small_")
    assert max(err.values()) < 1e-12, err


@pytest.mark.parametrize("arch, steps", [("Res", 60), ("Ful", STEPS), ("Mono", STEPS)])
def test_lbexp_reproduces_the_codes_seed0_trace_until_the_dynamics_amplify_rounding(arch, steps):
    p, raw = _run(ARCH[arch], "kernel", steps=steps)
    err = _errors(p, raw, arch, steps=steps)
    assert max(err.values()) < 1e-12, err


@pytest.mark.parametrize("arch", ["Res", "Ful"])
def test_the_true_gradient_departs_from_the_code(arch):
    p, raw = _run(ARCH[arch], "kernel", ["deviation.grad_transposed=false"])
    err = _errors(p, raw, arch)
    assert err["theta"] > 1e-3 and err["x"] > 1e-6, err
