"""lbexp benchmarks, measured side by side in one run; medians and ratios (the machines are noisy).

    python benchmarks/bench.py            # all sections
    python benchmarks/bench.py rhs sim    # some of them; --help lists each (SECTIONS below)
"""

import dataclasses
import math
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time

for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(v, "1")

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

# LBEXP_BENCH_TINY=1: every loop a few repetitions, every repeat twice: a smoke run that shows a section
# still runs and prints its figures (tests/test_bench.py), not a measurement
TINY = os.environ.get("LBEXP_BENCH_TINY") == "1"


def many(n):
    """A loop's repetitions: n, or a handful in a tiny run."""
    return max(2, int(n) // 10_000) if TINY else int(n)


def seeds(n):
    """A command-line section's seeds: n, or 2 in a tiny run."""
    return 2 if TINY else n


# a tiny run's runs are 0.2 s long, so that a section's whole command line runs in seconds
SHORT_RUN = ["horizon=0.2"] if TINY else []


def times(n):
    """How many times a measurement is repeated for its median: n, or 2 in a tiny run."""
    return 2 if TINY else n

from lbexp.api import compose, simulate  # noqa: E402
from lbexp.config.plant import plant_of  # noqa: E402
from lbexp.config.resolved import edit  # noqa: E402
from lbexp.core import closed_loop, plants, problem  # noqa: E402
from lbexp.core.compiled import calls, codegen, fusion, host, jitcache, lanes, rhs, target, weights  # noqa: E402


def med(xs):
    return statistics.median(xs)


def _cpu_ticks():
    """(steal, total) jiffies of all CPUs from /proc/stat; None where there is no such file."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:9]]
    except OSError:
        return None
    return v[7], sum(v)


def _stolen(before, wall):
    """The hypervisor's share of the CPU time since `before` (steal time), and the wall time less
    half the stolen CPU seconds: with both cores busy, to first order what the sweep would have
    taken had nothing been stolen."""
    after = _cpu_ticks()
    if before is None or after is None or after[1] == before[1]:
        return "steal n/a"
    steal = (after[0] - before[0]) / os.sysconf("SC_CLK_TCK")
    return (f"the host stole {100 * (after[0] - before[0]) / (after[1] - before[1]):.0f} % of the CPU time "
            f"({steal:.1f} CPU s; the wall less half of that: {wall - steal / 2:.1f} s)")


@njit
def _imul_chain(n, x):
    for _ in range(n):
        x = x * x          # odd times odd stays odd: never zero, never simplified away
    return x


def _clock_hz():
    """The core's clock now, in Hz, from a chain of dependent 64-bit integer multiplies (3 cycles each
    on every x86 core since 2008): on these VMs it moved between 2.0 and 3.4 GHz within minutes, with
    no steal time, and every figure here moves with it."""
    _imul_chain(10, 3)
    ts = []
    for _ in range(5):
        t = time.perf_counter()
        _imul_chain(20_000_000, 3)
        ts.append(time.perf_counter() - t)
    return 3 * 20_000_000 / min(ts)


def _clock():
    return f"core clock {_clock_hz() / 1e9:.2f} GHz"


@njit(error_model="numpy")
def _rhs_loop(reps, net, pid, t, x, th, th2, masks, mi, gamma, sizes, bias, fpar, buf, noise):
    n, m, P = x.shape[0], sizes[sizes.shape[0] - 1], th.shape[0]
    delta0, out, e, u = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    xd, xdd, fx, dx, dth = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(P)
    aux = np.empty((4, n))
    acc = 0.0
    for r in range(reps):
        rhs.rhs(plants.f, plants.xd, plants.xd_dot, net, pid, t + r * 1e-9, True, x, th, th2, masks, mi, gamma,
                    sizes, bias, fpar, buf, delta0, xd, xdd, fx, e, u, out, dx, dth, rhs.NET_ON, aux, noise[0])
        acc += dth[0]
    return acc


@njit(error_model="numpy")
def _plain_rhs_loop(reps, sizes, th, x, t, gamma, ke, ks, masks, mi, theta_bar, bias):
    """The same evaluation as rhs.rhs (paper plant, network forward and backward, control law,
    projection), written as plain numba: loops over runtime sizes, math.tanh, the weights read
    in the reference's layout. What a user gets by writing the maths directly in numba; the
    baseline of `rhs` (issue 32)."""
    L, n, P = sizes.shape[0], x.shape[0], th.shape[0]
    W = 0
    for j in range(L):
        W = max(W, sizes[j])
    acts, slopes = np.zeros((L, W)), np.zeros((L, W))
    delta, dnext, dth = np.zeros(W), np.zeros(W), np.zeros(P)
    out, xd, xdd, fx, u, dx = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    offs = np.zeros(L, np.int64)
    for j in range(1, L):
        offs[j] = offs[j - 1] + sizes[j - 1] * sizes[j]
    acc = 0.0
    for r in range(reps):
        tt = t + r * 1e-9
        plants.paper.xd(tt, xd)
        plants.paper.xd_dot(tt, xdd)
        plants.paper.f(x, fx)
        for i in range(n):
            acts[0, i] = x[i]
        if bias:
            acts[0, n] = 1.0
        for j in range(L - 1):                       # forward: z = V_j^T a_j, then phi
            La, Lb = sizes[j], sizes[j + 1]
            for b in range(Lb):
                z = 0.0
                for a in range(La):
                    z += th[offs[j] + a * Lb + b] * acts[j, a]
                if j + 1 < L - 1:
                    tz = math.tanh(z)
                    acts[j + 1, b] = masks[mi, j, b] * tz
                    slopes[j + 1, b] = masks[mi, j, b] * (1.0 - tz * tz)
                else:
                    out[b] = z
        for i in range(n):
            delta[i] = gamma * (x[i] - xd[i])
        for j in range(L - 2, -1, -1):               # backward: dth_j = a_j delta^T, delta <- R phi' V_j delta
            La, Lb = sizes[j], sizes[j + 1]
            for a in range(La):
                s = 0.0
                for b in range(Lb):
                    dth[offs[j] + a * Lb + b] = acts[j, a] * delta[b]
                    s += th[offs[j] + a * Lb + b] * delta[b]
                dnext[a] = slopes[j, a] * s
            for a in range(La):
                delta[a] = dnext[a]
        for i in range(n):                           # the control law
            e = x[i] - xd[i]
            u[i] = xdd[i] - out[i] - ke * e - ks * np.sign(e)
            dx[i] = fx[i] + u[i]
        th2 = 0.0
        for i in range(P):
            th2 += th[i] * th[i]
        if th2 >= theta_bar * theta_bar:             # the projection
            ttau = 0.0
            for i in range(P):
                ttau += th[i] * dth[i]
            if ttau > 0.0:
                for i in range(P):
                    dth[i] -= th[i] * ttau / th2
        acc += dth[0] + dx[0]
    return acc


def _per_call(loop, args, reps, slp=False):
    """Microseconds a call of `loop(reps, *args)` takes per repetition, 7 times, after a warm-up
    that compiles it (with the kernel's SLP setting if slp)."""
    if slp:
        with target.slp_vectorize():
            loop(10, *args)
    else:
        loop(10, *args)
    ks = []
    reps = many(reps)
    for _ in range(times(7)):
        t = time.perf_counter()
        loop(reps, *args)
        ks.append((time.perf_counter() - t) / reps * 1e6)
    return ks


def _time_plain(p, mi, theta_bar, reps=50_000):
    return _per_call(_plain_rhs_loop, (p.sizes, p.theta0, p.x0, 0.3, 100.0, p.ke, p.ks, p.masks, mi, theta_bar, p.bias),
                     reps)


def _rhs_args(p, mi, theta_bar):
    fpar, _ = host.params(p)
    fpar[2] = theta_bar
    th2 = float(p.theta0 @ p.theta0)
    return (jitcache.net_address(p.sizes, p.act_code), plants.code(p.plant), 0.3, p.x0, p.theta0, th2, p.masks, mi,
            100.0, p.sizes, p.bias, fpar, np.zeros(codegen.buffer_size(p.sizes)), p.noise)


def _time_rhs(args, reps=200_000):
    return _per_call(_rhs_loop, args, reps, slp=True)


def _problems(overrides, B):
    """The Problems of seeds 0 .. B - 1 of one config: composed once, each seed by edit (a Hydra
    composition costs a large part of a second)."""
    cfg = compose(overrides)
    return [problem.build(c, plant_of(c)) for c in (edit(cfg, {"seed": s}) for s in range(B))]


def bench_rhs():
    print("## rhs: one right-hand-side evaluation of the paper network (670 weights): plant, network forward and")
    print("##      backward, control law, projection; median of 7 runs of 200,000 (kernel), 50,000 (plain numba)")
    print(f"##      or 200 (numpy reference), alternated ({_clock()})")
    cfg = compose(["offtraj.points=0"])
    p = problem.build(cfg, plant_of(cfg))
    th2 = float(p.theta0 @ p.theta0)
    mi = 0
    ks, ps_ = [], []
    for _ in range(times(3)):
        ks += _time_rhs(_rhs_args(p, mi, p.theta_bar))
        ps_ += _time_plain(p, mi, p.theta_bar)
    print(f"with masks     lbexp {med(ks):6.3f} us   plain numba {med(ps_):6.3f} us   ratio {med(ps_) / med(ks):5.2f}x   "
          f"(issue 32: >= 10x and <= 0.45 us)")
    for label, mi, theta_bar in (("with masks", 0, p.theta_bar), ("without masks", p.masks.shape[0] - 1, p.theta_bar),
                                 ("projection on", p.masks.shape[0] - 1, 0.5 * np.sqrt(th2))):
        ks = _time_rhs(_rhs_args(p, mi, theta_bar))
        rs = []
        q = dataclasses.replace(p, theta_bar=theta_bar)        # a Problem is frozen
        n_ref = many(200)
        for _ in range(times(7)):
            t = time.perf_counter()
            for _ in range(n_ref):
                closed_loop.evaluate(q, 0.3, q.x0, q.theta0, q.masks[mi], 100.0)
            rs.append((time.perf_counter() - t) / n_ref * 1e6)
        print(f"{label:14s} kernel {med(ks):6.2f} us   reference {med(rs):8.1f} us   ratio {med(rs) / med(ks):6.0f}x")
    _rhs_two_link(p)
    _rhs_batched()


def _rhs_two_link(paper):
    """The two-link arm's right-hand side (issue 26) beside the paper plant's, alternated in one run:
    the same network depth and width, 4 inputs and 2 outputs; the filtered-error law and M(q), M(q)^-1."""
    cfg = compose(["plant=two_link", "gains.alpha=5", "offtraj.points=0"])
    arm = problem.build(cfg, plant_of(cfg))
    print(f"## rhs, two-link arm ({len(arm.theta0)} weights) beside the paper plant ({len(paper.theta0)}), with masks,"
          " alternated; median of 7 x 200,000")
    a_args, p_args = _rhs_args(arm, 0, arm.theta_bar), _rhs_args(paper, 0, paper.theta_bar)
    ta, tp = [], []
    for _ in range(times(3)):
        ta += _time_rhs(a_args)
        tp += _time_rhs(p_args)
    print(f"two_link       kernel {med(ta):6.2f} us   paper {med(tp):6.2f} us   ratio {med(ta) / med(tp):5.2f}   per weight "
          f"{med(ta) / len(arm.theta0) * 1e3:5.2f} ns vs {med(tp) / len(paper.theta0) * 1e3:5.2f} ns")


def _flops(p):
    """Double-precision operations of one evaluation, counted from the pass (an estimate of the
    useful work: forward th v and its sum, 2P; backward v d, th d and its sum, 3P; lbexp's tanh,
    about 40 a neuron; the weight update and its sum of squares, about 4P for RK4 per stage)."""
    P = int(p.theta0.shape[0])
    hidden = int(sum(p.sizes[1:-1]))
    return 2 * P + 3 * P + 40 * hidden + 4 * P


def _peak(clock_hz):
    """The core's double-precision peak: two FMA ports, vector_bits / 64 lanes, 2 operations an FMA."""
    return 2 * (target.cpu_target()[1] // 64) * 2 * clock_hz


def _rhs_batched(reps=5):
    B = target.host_lanes()
    reps, horizon = times(reps), (0.05 if TINY else 1)
    print("## rhs, seed-batched (issue 15): a whole run (paper network, RK4, 1 s) per evaluation and seed, the")
    print(f"##      batched kernel ({B} seeds, one a lane) vs the single-seed kernel on the same seeds, alternated,")
    print(f"##      median of {reps}; every lane checked against its single-seed run bit for bit")
    hz = _clock_hz()
    # a user plant (plant.target): its scalar functions are called lane by lane
    user = ["plant.name=custom", "plant.target=tests.user_plants:pendulum", "dropout.until=1"]
    for label, extra in (("with masks", ["dropout.until=1"]), ("without masks", ["dropout=none"]),
                         ("user plant", user)):
        ps = _problems([f"horizon={horizon}", "offtraj.points=0"] + extra, B)
        host.simulate_batch(ps, B)
        host.simulate(ps[0])
        tb, t1, same = [], [], True
        for _ in range(reps):
            rb = host.simulate_batch(ps, B)
            tb.append(rb[0].wall_s / rb[0].rhs_evals)
            singles = [host.simulate(p) for p in ps]
            t1.append(sum(r.wall_s for r in singles) / sum(r.rhs_evals for r in singles))
            same &= all(np.array_equal(a.traj, b.traj, equal_nan=True) and np.array_equal(a.theta_final, b.theta_final)
                        for a, b in zip(rb, singles))
        a, b = med(t1), med(tb)
        fl = _flops(ps[0])
        print(f"{label:14s} single {a * 1e6:5.3f} us   batched {b * 1e6:5.3f} us a seed   ratio {b / a:4.2f}x   "
              f"peak share {fl / a / _peak(hz) * 100:4.1f} % vs {fl / b / _peak(hz) * 100:4.1f} %   "
              f"(same bits: {same})")
    print(f"##      peak: {_peak(hz) / 1e9:.1f} GFLOP/s ({target.cpu_target()[1]}-bit vectors, two FMA ports, "
          f"{hz / 1e9:.2f} GHz); {_flops(ps[0])} operations an evaluation (bench.py _flops)")


def _net_pass(sizes, code, vector_activation):
    """A network pass generated with or without simd.act_block, compiled as the kernel's is."""
    mod = jitcache.net_module(codegen.source(sizes, code, vector_activation=vector_activation))
    jitcache.build([jitcache.net_task(mod)])
    return mod._cfunc


def bench_net():
    print("## net: one right-hand-side evaluation (as `rhs`), the network pass applying phi and phi' lane by")
    print("##      lane through memory vs in registers (simd.act_block); alternated, median of 15 runs of 100,000")
    for act in ("tanh", "sigmoid"):
        cfg = compose(["offtraj.points=0", f"network.activation={act}"])
        p = problem.build(cfg, plant_of(cfg))
        passes = [_net_pass(p.sizes, p.act_code, v) for v in (False, True)]     # kept alive: the addresses
        for label, mi in (("with masks", 0), ("without masks", p.masks.shape[0] - 1)):
            def args(cf):                 # rhs's as the rhs section passes them, with this pass's address
                return (cf.address, *_rhs_args(p, mi, p.theta_bar)[1:])
            with target.slp_vectorize():
                same = [_rhs_loop(2000, *args(cf)) for cf in passes]
            assert same[0] == same[1], same
            ts, reps = ([], []), many(100_000)
            for _ in range(times(15)):
                for cf, acc in zip(passes, ts):
                    t = time.perf_counter()
                    _rhs_loop(reps, *args(cf))
                    acc.append((time.perf_counter() - t) / reps * 1e6)
            print(f"{act:8s} {label:14s} lane by lane {med(ts[0]):5.2f} us   act_block {med(ts[1]):5.2f} us   "
                  f"ratio {med(ts[0]) / med(ts[1]):4.2f}x   (same result: checked)")


# The passes over the weights as the kernel wrote them before weights.py: plain loops, and the
# sum of squares as 32 scalar lanes written out, which LLVM's SLP vectoriser packs into vectors
# (a lane array indexed in a loop is not promoted to registers and runs 10x slower).
_LANE_SUMSQ = "\n".join(
    ["def lane_sumsq(a):", "    n = a.shape[0]", "    full = n - n % 32", "    " + " = ".join(f"s{k}" for k in range(32)) + " = 0.0",
     "    for i in range(0, full, 32):"] + [f"        s{k} += a[i + {k}] * a[i + {k}]" for k in range(32)]
    + [f"    if n > full + {k}:\n        s{k} += a[full + {k}] * a[full + {k}]" for k in range(31)]
    + [f"    t{k} = (s{k} + s{k + 8}) + (s{k + 16} + s{k + 24})" for k in range(8)]
    + [f"    u{k} = t{k} + t{k + 4}" for k in range(4)] + [f"    w{k} = u{k} + u{k + 2}" for k in range(2)]
    + ["    return w0 + w1"])
_ns = {}
exec(_LANE_SUMSQ, _ns)
_lane_sumsq = njit(error_model="numpy")(_ns["lane_sumsq"])


@njit(error_model="numpy")
def _weight_loops(reps, th, ths, dth, kth, c):
    acc = 0.0
    for r in range(reps):
        for st in range(3):
            if st == 0:
                for i in range(th.shape[0]):
                    d = dth[i]
                    kth[i] = d
                    ths[i] = th[i] + c * d
            else:
                for i in range(th.shape[0]):
                    d = dth[i]
                    kth[i] = kth[i] + 2.0 * d
                    ths[i] = th[i] + c * d
            acc += _lane_sumsq(ths)
        for i in range(th.shape[0]):
            th[i] = th[i] + 1e-12 * (kth[i] + dth[i])
        acc += _lane_sumsq(th)
    return acc


@njit(error_model="numpy")
def _weight_vector(reps, th, ths, dth, kth, c):
    acc = 0.0
    for r in range(reps):
        for st in range(3):
            acc += weights.rk4_stage(th, dth, kth, ths, c, st == 0)
        acc += weights.rk4_final(th, kth, dth, 1e-12)
    return acc


def bench_weights():
    print("## weights: one RK4 step's passes over the 670 weights (three stage updates, the final update, four")
    print("##          sums of squares), per evaluation; loops as before vs weights.py's vector code, alternated,")
    print("##          median of 9 runs of 100,000 steps")
    rng = np.random.default_rng(0)
    a = [rng.normal(0, 1, 670) for _ in range(4)]
    b = [x.copy() for x in a]
    with target.slp_vectorize():
        _weight_loops(1, *a, 5e-5)
    _weight_vector(1, *b, 5e-5)
    assert _weight_loops(3, *a, 5e-5) == _weight_vector(3, *b, 5e-5) and all(np.array_equal(x, y) for x, y in zip(a, b))
    lo, ve, n = [], [], many(100_000)
    for _ in range(times(9)):
        for f, acc in ((_weight_loops, lo), (_weight_vector, ve)):
            t = time.perf_counter()
            f(n, *a, 5e-5)
            acc.append((time.perf_counter() - t) / (4 * n) * 1e9)
    print(f"loops {med(lo):5.0f} ns   vector code {med(ve):5.0f} ns   ratio {med(lo) / med(ve):4.1f}x   (same bits: checked)")


def bench_sim():
    print(f"## sim: one full paper simulation (10 s, Dropout DNN, seed 0), wall_s of the loop ({_clock()})")
    for label, ov in (("default (rk4, dt=1e-4)", []), ("rk4, dt=1e-4", ["solver=rk4", "solver.dt=1e-4"]),
                      ("euler, dt=1e-4", ["solver=euler", "solver.dt=1e-4"])):
        cfg = compose(["offtraj.points=0"] + ov)
        simulate(cfg)
        ws = [simulate(cfg).metrics["wall_s"] for _ in range(3)]
        m = simulate(cfg).metrics
        print(f"{label:24s} {med(ws) * 1e3:8.0f} ms   ({m['rhs_evals']} rhs evals, {med(ws) / m['rhs_evals'] * 1e6:.2f} us each)")


def bench_profile(reps=7, horizon=3.0):
    """Where one right-hand-side evaluation goes, by ablation of real runs (wall_s / rhs_evals of
    the compiled loop): each configuration differs from the paper's Dropout DNN run in one part,
    alternated, medians of `reps`. The differences are the parts' costs."""
    reps, horizon = times(reps), (0.2 if TINY else horizon)
    print(f"## profile: one RHS evaluation of the paper network (670 weights), by ablation of real {horizon:g} s runs;")
    print(f"##          wall_s / rhs_evals, alternated, median of {reps} ({_clock()})")
    base = ["offtraj.points=0", f"horizon={horizon}", f"metrics.transient_end={round(horizon / 3, 2):g}"]
    runs = {"paper (full)": [], "projection off": ["projection=none"], "recording every 1 ms": ["record.interval=1e-3"],
            "frozen (Gamma = 0)": ["variant=frozen"], "no network (feedback)": ["variant=feedback"]}
    cfgs = {k: compose(base + v) for k, v in runs.items()}
    for c in cfgs.values():
        simulate(c)                                  # compiled and warm
    us = {k: [] for k in cfgs}
    for _ in range(reps):
        for k, c in cfgs.items():
            m = simulate(c).metrics
            us[k].append(m["wall_s"] / m["rhs_evals"] * 1e6)
    u = {k: med(v) for k, v in us.items()}
    full = u["paper (full)"]
    for k in cfgs:
        print(f"{k:24s} {u[k]:6.3f} us")
    parts = {"network: forward, backward, theta_hat stage arithmetic": full - u["no network (feedback)"],
             "  of which the update law (backward pass, theta_hat)": full - u["frozen (Gamma = 0)"],
             "projection": full - u["projection off"],
             "recording every 1 ms, beyond every 10 ms (the default)": u["recording every 1 ms"] - full,
             "plant, control law, x integration, the rest": u["no network (feedback)"]}
    for k, v in parts.items():
        print(f"{k:56s} {v:6.3f} us  {100 * v / full:5.1f} %")
    print(f"target: 0.45 us per evaluation single-seed (issue 32); now {full:.3f} us, ratio {full / 0.45:.2f}")
    B = target.host_lanes()
    print(f"## the same runs seed-batched ({B} lanes, seeds 0..{B - 1}), per evaluation and seed, beside single-seed seed 0;")
    print("##   with the update fused into the backward pass (host.FUSE, the default) and without; alternated")
    rows = {k: v for k, v in runs.items() if k in ("paper (full)", "frozen (Gamma = 0)", "no network (feedback)")}
    for k, v in rows.items():
        ps = _problems(base + v, B)
        ts = {"single": [], "fused": [], "separate": []}
        host.simulate_batch(ps, B)
        for _ in range(reps):
            r = host.simulate(ps[0])
            ts["single"].append(r.wall_s / r.rhs_evals * 1e6)
            for label, fuse in (("fused", True), ("separate", False)):
                host.FUSE = fuse
                rb = host.simulate_batch(ps, B)
                ts[label].append(rb[0].wall_s / rb[0].rhs_evals * 1e6)
            host.FUSE = True
        m = {a: med(b) for a, b in ts.items()}
        print(f"{k:24s} single {m['single']:6.3f} us   batched {m['fused']:6.3f} us a seed (separate passes "
              f"{m['separate']:6.3f})   single / batched {m['single'] / m['fused']:4.2f}x")


def bench_overhead():
    from lbexp.config.sweep import expand
    from lbexp.execution.job import execute
    from lbexp.execution.runner import jobs
    print("## overhead: per-run cost outside the simulation (paper config, 10 s horizon)")
    for seeds in (30, 300):
        ts = []
        for _ in range(3):
            t = time.perf_counter()
            expand(["offtraj.points=0", f"seed=range(0,{seeds})"])
            ts.append((time.perf_counter() - t) / seeds * 1e3)
        print(f"composition+validation, one grid point x {seeds} seeds: {med(ts):6.2f} ms a run")
    cfg = compose(["offtraj.points=0"])
    rec = execute(jobs([cfg])[0])
    tp = []
    for _ in range(20):
        t = time.perf_counter()
        pickle.loads(pickle.dumps(rec, protocol=pickle.HIGHEST_PROTOCOL))
        tp.append((time.perf_counter() - t) * 1e3)
    prov = "lbexp sweep"          # the command line recorded with each row
    tw, tf = [], []
    for rep in range(3):
        files, summary = _store_writes(rec, prov, f"{rep:04x}")
        tw += files
        tf.append(summary)
    print(f"pickling a record (to a worker and back): {med(tp):6.2f} ms   ({len(pickle.dumps(rec)) / 1e6:.1f} MB)")
    print(f"trajectory + config files:                {med(tw):6.2f} ms")
    print(f"summary row and sync, flushed in a batch: {med(tf):6.2f} ms")
    _bench_commit(rec, prov)


def _store_writes(rec, prov, tag, n=32):
    """A fresh store's writes of n runs as a sweep's parent makes them: (ms of each run's files and
    summary row, ms a run of the summary part that commits them, its os.sync() included)."""
    from lbexp.record.columns import summary_row
    from lbexp.store import Store
    st = Store(tempfile.mkdtemp() + "/s").open_for_writing()
    files, rows = [], []
    for i in range(n):
        r = dataclasses.replace(rec, run_id=f"{tag}{i:012x}")
        t = time.perf_counter()
        files_ = st.encode_run_files(r)
        st.write_run_files(files_)
        rows.append(summary_row(r, prov, files_.digests))
        files.append((time.perf_counter() - t) * 1e3)
    t = time.perf_counter()
    st.write_summary(rows)
    return files, (time.perf_counter() - t) * 1e3 / n


def _bench_commit(rec, prov, n=32, reps=5):
    """A run's store writes, fsync per file (the store before group commit) vs one os.sync() per
    summary part, alternated."""
    from lbexp.store import files as files_mod
    from lbexp.store import store as store_mod
    group = files_mod.atomic_write
    per_file = lambda path, write, fsync=True: group(path, write, True)   # noqa: E731
    out = {"fsync per file": [], "group commit": []}
    for rep in range(reps):
        for label, aw in (("fsync per file", per_file), ("group commit", group)):
            store_mod.atomic_write = files_mod.atomic_write = aw      # the store's writes and write_bytes'
            try:
                files, summary = _store_writes(rec, prov, f"{rep:04x}", n)
                out[label].append(sum(files) / n + summary)
            finally:
                store_mod.atomic_write = files_mod.atomic_write = group
    a, b = med(out["fsync per file"]), med(out["group commit"])
    print(f"store writes of a run, {n} runs a part (median of {reps}): fsync per file {a:.2f} ms, "
          f"group commit {b:.2f} ms, ratio {a / b:.2f}x")


def _cli(args, cwd, env=None):
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "lbexp", *args], capture_output=True, text=True, cwd=cwd,
                         env={**os.environ, **(env or {})})
    if out.returncode:
        raise SystemExit(out.stderr)
    return time.perf_counter() - t


def bench_compile():
    print("## compile: wall time of `lbexp run offtraj.points=0 horizon=0.01` (a 100-step run), in a new process")
    d = tempfile.mkdtemp()
    env = {"LBEXP_KERNEL_DIR": f"{d}/k", "NUMBA_CACHE_DIR": f"{d}/nc"}
    for label, ov in (("empty caches (the loop, the sums and the paper's network pass compile)", []),
                      ("a new network shape (its pass compiles)", ["network.width=11"]),
                      ("a new activation (its pass compiles)", ["network.activation=sigmoid"]),
                      ("everything cached", ["network.width=11"])):
        w = _cli(["run", "offtraj.points=0", "horizon=0.01", *ov, "--store", f"{d}/s"], d, env)
        print(f"{label:72s} {w:6.1f} s")
    # the seed-batched kernel's own compilation: a sweep of one full batch (its loop and pass), then again
    B = target.host_lanes()
    for label, s0 in ((f"the batched kernel, {B} lanes (its loop and the paper's batched pass compile)", 100),
                      ("the batched kernel, cached", 100 + B)):
        w = _cli(["run", "-m", "offtraj.points=0", "horizon=0.01", f"seed=range({s0},{s0 + B})", "--store",
                  f"{d}/s"], d, env)
        print(f"{label:72s} {w:6.1f} s")


def bench_sweep(n_seeds=8):
    import pandas as pd
    n_seeds = seeds(n_seeds)
    print(f"## sweep: lbexp run --multirun, paper configuration, {n_seeds} seeds, 2 workers (JIT cache warm)")
    d = tempfile.mkdtemp()
    _cli(["run", "offtraj.points=0", "horizon=0.1", "--store", f"{d}/warm"], d)     # warm the JIT cache
    ticks = _cpu_ticks()
    wall = _cli(["run", "-m", f"seed=range(0,{n_seeds})", "runner.workers=2", *SHORT_RUN, "--store", f"{d}/s", "-q"], d)
    stolen = _stolen(ticks, wall)
    df = pd.read_parquet(f"{d}/s/summary")
    sim = df["wall_s"].sum() / 2
    print(f"{n_seeds} runs in {wall:.1f} s: {n_seeds / wall * 60:.1f} runs/min; simulation {sim:.1f} s per worker, "
          f"not simulation {wall - sim:.1f} s ({(wall - sim) / n_seeds * 1e3:.0f} ms a run: process start, imports, "
          f"composition, worker spawn, pickling, store writes); {stolen}")


# A process's own peak resident set, in KiB. Not ru_maxrss: Linux carries the maximum of the image
# a process replaced at exec into it, and subprocess execs from a copy of this benchmark process,
# so after the other sections had grown it, ru_maxrss reported this process's size (164 MiB for
# one run read as 283 after `rhs` and `net`). VmHWM is the peak of the new image alone.
_PEAK_KIB = ("import resource\n"
             "def peak():\n"
             "    try:\n"
             "        return next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM:'))\n"
             "    except OSError:\n"
             "        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n")


SWEEP_HORIZON = 0.05 if TINY else 0.5


def _sweep_peak(n_runs):
    """(wall s, parent MiB, largest worker MiB, rows stored, parent CPU s) of a short-horizon sweep."""
    import pandas as pd
    d = tempfile.mkdtemp()
    code = ("import resource, sys; from typer.testing import CliRunner; from lbexp.cli import app;"
            f"r = CliRunner().invoke(app, ['run', '-m', 'horizon={SWEEP_HORIZON}', 'solver.dt=1e-3', 'offtraj.points=0', "
            f"'seed=range(0,{n_runs})', '--store', '{d}/s', '-q']); assert r.exit_code == 0, r.output;"
            "u = resource.getrusage(resource.RUSAGE_SELF);" + _PEAK_KIB +
            # the workers are the pool's fork server's children: only once the server has exited
            # and been reaped do their peaks count among this process's children (private API)
            "from multiprocessing import forkserver; fs = forkserver._forkserver;"
            "fs._stop() if hasattr(fs, '_stop') else None;"
            "print(peak(), resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, u.ru_utime + u.ru_stime)")
    t = time.perf_counter()
    parent, child, cpu = map(float, subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                            check=True).stdout.split())
    wall = time.perf_counter() - t
    df = pd.read_parquet(f"{d}/s/summary")
    return wall, parent / 1024, child / 1024, len(df), cpu


def bench_memory():
    print("## memory: peak resident set size; per-run cost of a long sweep")
    over = ["offtraj.points=0", *SHORT_RUN]
    code = (f"import lbexp.api as a; c = a.compose({over!r}); a.simulate(c);" + _PEAK_KIB +
            "print(peak(), c.horizon, c.record.interval)")
    one, horizon, every = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                         check=True).stdout.split()
    print(f"one paper run ({float(horizon):g} s, samples every {float(every):g} s), whole process: "
          f"{int(one) / 1024:.0f} MiB")
    small, big = (4, 8) if TINY else (100, 500)
    res = {n: _sweep_peak(n) for n in (small, big)}
    for n, (wall, parent, child, rows, sim) in res.items():
        print(f"{n:4d}-run sweep ({SWEEP_HORIZON:g} s horizon, 2 workers): {rows} rows in {wall:5.1f} s; parent {parent:.0f} MiB, "
              f"largest worker {child:.0f} MiB")
    per_run = (res[big][4] - res[small][4]) / (big - small) * 1e3
    print(f"marginal parent CPU per run (composition share, unpickling, summary row, trajectory and config "
          f"writes; runs {small + 1}..{big}): {per_run:.1f} ms")


def _table1(d, label, n_seeds, extra=(), env=None):
    import pandas as pd
    store = f"{d}/table1-{label}"
    t, ticks = time.perf_counter(), _cpu_ticks()
    out = subprocess.run([sys.executable, "-m", "lbexp", "run", "-m", "experiment=paper_table1",
                          f"seed=range(0,{n_seeds})", "runner.workers=2", *SHORT_RUN, *extra, "--store", store, "-q"],
                         capture_output=True, text=True, cwd=d, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t
    if out.returncode:
        raise SystemExit(out.stderr)
    stolen = _stolen(ticks, wall) + f"; {_clock()} after"
    df = pd.read_parquet(f"{store}/summary")
    sim = df["wall_s"].sum()
    print(f"{label}: {len(df)} runs in {wall:5.1f} s ({len(df) / wall * 60:.0f} runs/min); simulation "
          f"{sim / len(df):.2f} s a run, {sim / df['rhs_evals'].sum() * 1e6:.2f} us per evaluation and seed; "
          f"{wall - sim / 2:.1f} s of the wall is not simulation; {stolen}")
    return wall, df


def bench_table1(n_seeds=30, big=100):
    """A tiny run leaves out the cold-cache sweep: its compilations take minutes, whatever the size
    (the compile section, and tests/test_bench.py's slow test, time them)."""
    n_seeds, big = seeds(n_seeds), seeds(big) + 1
    print(f"## table1: lbexp run --multirun experiment=paper_table1 'seed=range(0,{n_seeds})', 2 workers: seed-batched")
    print("##         (solver.batch=auto) and single-seed (solver.batch=1), warm caches, then batched on empty caches,")
    print(f"##         and batched at {big} seeds")
    d = tempfile.mkdtemp()
    _cli(["run", "offtraj.points=0", "horizon=0.01", "--store", f"{d}/warm"], d)     # warm the caches
    _cli(["run", "-m", "offtraj.points=0", "horizon=0.01", "seed=range(0,8)", "--store", f"{d}/warm"], d)
    wb, _ = _table1(d, "batched, warm", n_seeds)
    w1, df1 = _table1(d, "single-seed, warm", n_seeds, ["solver.batch=1"])
    ideal = len(df1) * float(df1["wall_s"].median()) / 2
    print(f"batched wall / single-seed wall = {wb / w1:.2f}; batched wall / (runs x median single-seed wall_s / 2 "
          f"workers = {ideal:.1f} s) = {wb / ideal:.2f} (issue 15's target: 0.30)")
    if not TINY:
        _table1(d, "batched, cold cache", n_seeds, env={"LBEXP_KERNEL_DIR": f"{d}/k", "NUMBA_CACHE_DIR": f"{d}/nc"})
    _table1(d, f"batched, warm, {big} seeds", big)


def bench_ladder(n_seeds=100, select=10):
    """The attribution ladder as the README runs it (issue 22's budget: 5 minutes on 2 cores, warm caches),
    and what of its wall is not simulation: most of its runs take milliseconds."""
    import pandas as pd
    n_seeds, select = seeds(n_seeds), min(select, seeds(n_seeds))
    print(f"## ladder: lbexp run --multirun experiment=authors_ladder 'seed=range(0,{n_seeds})' && "
          f"lbexp report ladder --select {select}, 2 workers, warm caches")
    d = tempfile.mkdtemp()
    _cli(["run", "-m", "experiment=authors_ladder", "seed=0", *SHORT_RUN, "--store", f"{d}/warm", "-q"], d)    # warm every shape
    t, ticks = time.perf_counter(), _cpu_ticks()
    run = _cli(["run", "-m", "experiment=authors_ladder", f"seed=range(0,{n_seeds})", *SHORT_RUN, "--store", f"{d}/s",
                "-q"], d)
    rep = _cli(["report", "ladder", "--select", str(select), "--store", f"{d}/s", "--out", f"{d}/r"], d)
    wall = time.perf_counter() - t
    stolen = _stolen(ticks, wall) + f"; {_clock()} after"
    df = pd.read_parquet(f"{d}/s/summary")
    sim = df["wall_s"].sum()
    short = df[df["solver.dt"] >= 1e-3]
    print(f"sweep {run:5.1f} s + report {rep:4.1f} s = {wall:5.1f} s for {len(df)} distinct runs (the rest shared between "
          f"rungs); simulation {sim:.1f} s over 2 workers, so {1e3 * (run - sim / 2) / len(df):.1f} ms a run is not "
          f"simulation; the {len(short)} runs at dt >= 1e-3 simulate in {1e3 * short['wall_s'].median():.1f} ms (median); "
          f"{stolen}")


def bench_resnet(n_seeds=100):
    """The Lb-ResNet's comparison and its report (issue 33's budget: 10 minutes on 2 cores), from an
    empty store, with the caches as they are (a cold kernel cache adds the compilations)."""
    import pandas as pd
    n_seeds = seeds(n_seeds)
    print(f"## resnet: lbexp run --multirun experiment=resnet_main 'seed=range(0,{n_seeds})' && lbexp report resnet, "
          "2 workers")
    d = tempfile.mkdtemp()
    t, ticks = time.perf_counter(), _cpu_ticks()
    run = _cli(["run", "-m", "experiment=resnet_main", f"seed=range(0,{n_seeds})", *SHORT_RUN, "--store", f"{d}/s",
                "-q"], d)
    rep = _cli(["report", "resnet", "--store", f"{d}/s", "--out", f"{d}/r"], d)
    wall = time.perf_counter() - t
    df = pd.read_parquet(f"{d}/s/summary")
    print(f"sweep {run:5.1f} s + report {rep:4.1f} s = {wall:5.1f} s for {len(df)} runs (budget 600 s); simulation "
          f"{df['wall_s'].sum():.1f} s over 2 workers, median {1e3 * df['wall_s'].median():.1f} ms a run; "
          f"{_stolen(ticks, wall)}")


def bench_factorial(n_seeds=30):
    """The 2^5 factorial over the authors' choices (issue 30's budget: 15 minutes on 2 cores warm) and its
    report: experiment=authors_factorial at n_seeds seeds, then lbexp report factorial."""
    n_seeds = seeds(n_seeds)
    print(f"## factorial: lbexp run --multirun experiment=authors_factorial 'seed=range(0,{n_seeds})' && "
          "lbexp report factorial, 2 workers, warm caches")
    d = tempfile.mkdtemp()
    _cli(["run", "-m", "experiment=authors_factorial", "seed=0", *SHORT_RUN, "--store", f"{d}/warm", "-q"], d)   # warm every shape
    t, ticks = time.perf_counter(), _cpu_ticks()
    run = _cli(["run", "-m", "experiment=authors_factorial", f"seed=range(0,{n_seeds})", *SHORT_RUN, "--store", f"{d}/s",
                "-q"], d)
    rep = _cli(["report", "factorial", "--store", f"{d}/s", "--out", f"{d}/r"], d)
    wall = time.perf_counter() - t
    print(f"sweep {run:5.1f} s + report {rep:4.1f} s = {wall:5.1f} s for {40 * n_seeds} runs; "
          f"{_stolen(ticks, wall)}; {_clock()} after")


def _startup_store(n=1000):
    """A store of n runs as a sweep writes them (one run's record under n seeds' configs and run
    ids, so that lbexp verify finds each config hashing to its id; two studies' labels)."""
    from lbexp.execution.job import execute
    from lbexp.execution.runner import jobs
    from lbexp.record.columns import summary_row
    from lbexp.record.identity import run_id
    from lbexp.store import Store
    cfg = compose(["horizon=0.05", "solver.dt=1e-3", "dropout.period=0.01", "dropout.until=0.03",
                   "gains.gamma_switch=[0.02]", "metrics.transient_end=0.02", "offtraj.points=0"])
    rec = execute(jobs([cfg])[0])
    st = Store(tempfile.mkdtemp() + "/s").open_for_writing()
    rows, ids = [], []
    for i in range(n):
        c = edit(cfg, {"seed": i})
        ids.append(run_id(c, rec.digests))
        r = dataclasses.replace(rec, run_id=ids[-1], cfg=c)
        files_ = st.encode_run_files(r)
        st.write_run_files(files_)
        rows.append(summary_row(r, "lbexp run", files_.digests))
        if len(rows) == 64:
            st.write_summary(rows)
            rows = []
    st.write_summary(rows)
    st.add_labels([(rid, "paper_table1" if i % 2 else "ablate_init", "dnn") for i, rid in enumerate(ids)])
    return st.root


def bench_startup(reps=7):
    """Wall time of the commands a user types most, in fresh processes, beside `python -c pass`
    (the interpreter's own start) and `import numba` (what the commands must not pay)."""
    reps, n = times(reps), (50 if TINY else 1000)
    print("## startup: fresh processes, medians of", reps)
    store = str(_startup_store(n))
    exe = [sys.executable, "-m", "lbexp"]
    cases = [("python -c pass", [sys.executable, "-c", "pass"]),
             ("python -c 'import numba'", [sys.executable, "-c", "import numba"]),
             ("lbexp --help", exe + ["--help"]), ("lbexp run --help", exe + ["run", "--help"]),
             (f"lbexp ls, {n}-run store", exe + ["ls", "--store", store]),
             (f"lbexp verify, {n}-run store", exe + ["verify", "--store", store])]
    took = {label: [] for label, _ in cases}
    for _ in range(reps):                      # alternated, so that a busy minute hits every case alike
        for label, cmd in cases:
            t = time.perf_counter()
            out = subprocess.run(cmd, capture_output=True, text=True)
            took[label].append(time.perf_counter() - t)
            if out.returncode:
                sys.exit(f"{label} failed: {out.stdout[-300:]}{out.stderr[-300:]}")
    base = med(took["python -c pass"])
    for label, _ in cases:
        print(f"{label:30s} {med(took[label]):6.3f} s   ({med(took[label]) - base:+.3f} s beside python -c pass)")


@njit(error_model="numpy")
def _batched_pass_loop(reps, netb, th, buf, masks, mo, delta0, out, dth, kth, junk, sc, gn):
    # the backward pass writing dth alone, as fusion.plain_mode sets it up (Q = dth, first, P a scratch)
    sc[0], sc[1], sc[2] = 0.0, 1.0, 0.0
    s = 0.0
    for _ in range(reps):
        buf[0] += 1e-9
        netb(th, buf, masks, mo, delta0, out, th, kth, junk, dth, sc, gn, 1)
        s += dth[0]
    return s


@njit(error_model="numpy")
def _single_loop(net, reps, th, dims, buf, masks, mi, delta0, out, dth):
    s = 0.0
    for _ in range(reps):
        buf[0] += 1e-9
        net(th, dims, buf, masks, mi, delta0, out, dth, 1)
        s += dth[0]
    return s


@njit(error_model="numpy")
def _stage_batched(reps, th, dth, kth, ths, sums, B):
    for _ in range(reps):
        lanes.rk4_stage(th, dth, kth, ths, sums, 0.001, reps < 0, 4)


@njit(error_model="numpy")
def _stage_single(reps, th, dth, kth, ths):
    x = 0.0
    for _ in range(reps):
        x += weights.rk4_stage(th, dth, kth, ths, 0.001, reps < 0)
    return x


def bench_batch(reps=20000):
    """Where the seed-batched kernel's time goes: its network pass and one RK4 stage's pass over
    the weights, per seed, against the single-seed kernel's, alternated (4 lanes)."""
    from lbexp.core import network
    B, reps = 4, many(reps)
    print(f"## batch: the paper network's pass and an RK4 stage over the weights, {B} seeds a batch vs one; "
          f"median of 7, alternated ({_clock()})")
    sizes = tuple(network.layer_sizes(3, 3, 7, 10, True))
    P, dims = network.n_weights(sizes), np.array(sizes, dtype=np.int64)
    rng = np.random.default_rng(0)
    netb = jitcache.batch_module(sizes, 0, B).netb
    net = jitcache.module(sizes, 0).net
    masks = (rng.uniform(size=(2, 7, 10, B)) < 0.5).astype(float)
    a = [host.aligned(rng.normal(0, 1, P * B)), host.aligned(np.zeros(codegen.batch_buffer_rows(sizes) * B)),
         host.aligned(masks), 0, host.aligned(rng.normal(size=3 * B)), np.empty(3 * B), host.aligned(np.zeros(P * B)),
         host.aligned(np.zeros(P * B)), host.aligned(np.zeros(P * B)), np.zeros(3), np.zeros(B)]
    a[1][:sizes[0] * B] = rng.normal(size=sizes[0] * B)
    one = [host.aligned(a[0][::B]), dims, np.zeros(codegen.buffer_size(sizes)),
           np.ascontiguousarray(masks[..., 0]), 0, host.aligned(a[4][::B]), np.empty(3), host.aligned(np.zeros(P))]
    one[2][:sizes[0]] = a[1][:sizes[0] * B:B]
    with target.slp_vectorize():
        _batched_pass_loop(10, netb, *a)
        _single_loop(net, 10, *one)
    tb, t1 = [], []
    for _ in range(times(7)):
        t = time.perf_counter()
        _batched_pass_loop(reps, netb, *a)
        tb.append((time.perf_counter() - t) / reps / B)
        t = time.perf_counter()
        _single_loop(net, reps, *one)
        t1.append((time.perf_counter() - t) / reps)
    print(f"network pass      single {med(t1) * 1e6:.3f} us   batched {med(tb) * 1e6:.3f} us a seed   "
          f"ratio {med(tb) / med(t1):.2f}x")
    for n_w in (160, P):   # the weight vectors of 4 seeds fit the 32 KiB L1 cache at 160, not at 670
        A = [host.aligned(rng.uniform(0, 1e-3, n_w * B)) for _ in range(4)]
        S = [host.aligned(rng.uniform(0, 1e-3, n_w)) for _ in range(4)]
        sums = np.zeros(B)
        _stage_batched(10, *A, sums, B)
        _stage_single(10, *S)
        n = many(4e6 / n_w)
        tb, t1 = [], []
        for _ in range(times(7)):
            t = time.perf_counter()
            _stage_batched(n, *A, sums, B)
            tb.append((time.perf_counter() - t) / n / B)
            t = time.perf_counter()
            _stage_single(n, *S)
            t1.append((time.perf_counter() - t) / n)
        print(f"RK4 stage, {n_w:4d} weights  single {med(t1) * 1e6:.3f} us   batched {med(tb) * 1e6:.3f} us a seed   "
              f"ratio {med(tb) / med(t1):.2f}x   ({4 * n_w * B * 8 / 1024:.0f} KiB of weight vectors a batch)")



@njit(error_model="numpy")
def _pass_loop(reps, addr, th, ths, kth, junk, buf, masks, n_masks, delta0, out, sc, gn, h2, dt):
    """lbexp's batched pass alone, called as the fused RK4 step calls it: the four stage kinds in
    turn, with fusion.fuse_mode's arrays (the loop around it does nothing else)."""
    for r in range(reps):
        st = r % 4
        TH = th if st == 0 else ths
        w0, k, P, Q, sc_, g = fusion.fuse_mode(th, kth, ths, junk, kth, sc, gn, 1, st, h2, dt)
        calls.call_netb(addr, TH, buf, masks, n_masks, 0, delta0, out, w0, k, P, Q, sc_, g, 1)


def _null_pass(n_out):
    """A pass of netb_c's signature that writes Phi_hat = 0 and ||dth||^2 = 0 and touches no weight:
    the batched loop around it is the loop alone (theta_hat then stays theta_hat(0))."""
    from numba import carray, cfunc

    @cfunc(jitcache.NETB_C_SIG)
    def null(th, buf, masks, n_masks, mo, delta0, out, w0, kth, P, Q, sc, gn, backward):
        o = carray(out, (n_out,))
        for i in range(n_out):
            o[i] = 0.0
        carray(gn, (1,))[0] = 0.0
    return null


def bench_roofline(reps=7):
    """Per evaluation and seed, as a share of the core's peak: lbexp's batched whole run, lbexp's
    pass inside a minimal loop, and the loop alone (the whole run around a null pass), measured
    alternately; the whole run's time outside the pass is the first less the second."""
    B = target.host_lanes()
    reps, horizon = times(reps), (0.05 if TINY else 1)
    hz = _clock_hz()
    ps = _problems([f"horizon={horizon}", "offtraj.points=0"], B)
    p = ps[0]
    fl, peak = _flops(p), _peak(hz)
    print(f"## roofline: the paper network (P = {p.theta0.shape[0]}), RK4, {horizon:g} s, {B} seeds a batch; the loop's "
          f"wall time per evaluation and seed, median of {reps}, alternated; peak {peak / 1e9:.1f} GFLOP/s, "
          f"{fl} operations an evaluation (the null pass's share: those operations at its speed)")
    addr = jitcache.netb_address(p.sizes, p.act_code, B)
    n, P = p.plant.n, p.theta0.shape[0]
    arr = [host.aligned(np.stack([q.theta0 for q in ps], axis=1))] + [host.aligned(np.zeros(P * B)) for _ in range(3)]
    buf = host.aligned(np.zeros(codegen.batch_buffer_rows(p.sizes) * B))
    buf[:n * B] = np.stack([q.x0 for q in ps], axis=1).ravel()
    buf[n * B:(n + 1) * B] = 1.0
    masks = host.aligned(np.stack([q.masks for q in ps], axis=-1))
    n_masks = masks.size // (int(p.sizes.shape[0] - 2) * int(p.sizes[1]) * B)
    delta0 = host.aligned(np.full(n * B, 1e-3))
    pass_args = (*arr, buf, masks, n_masks, delta0, np.zeros(n * B), np.zeros(3), np.zeros(B), 0.5 * p.dt, p.dt)
    null = _null_pass(n * B)
    real = jitcache.netb_address

    feedback = _problems([f"horizon={horizon}", "offtraj.points=0", "variant=feedback"], B)

    def whole(problems=ps):
        rs = host.simulate_batch(problems, B)
        return rs[0].wall_s / rs[0].rhs_evals

    def alone():
        jitcache.netb_address = lambda *a: null.address
        try:
            return whole()
        finally:
            jitcache.netb_address = real

    def pass_only():          # wall time, as the whole run's wall_s (the loop's own, without the host's setup)
        k = 4 * many(5000)
        t = time.perf_counter()
        _pass_loop(k, addr, *pass_args)
        return (time.perf_counter() - t) / k / B

    _pass_loop(4, addr, *pass_args)
    whole(), alone(), whole(feedback)
    tw, tp, tn, tf = [], [], [], []
    for _ in range(reps):
        tw.append(whole())
        tp.append(pass_only())
        tn.append(alone())
        tf.append(whole(feedback))
    w, q, z = med(tw), med(tp), med(tn)
    for label, t in (("batched whole run", w), ("its pass, minimal loop", q), ("the loop, null pass", z)):
        print(f"{label:24s} {t * 1e6:6.3f} us   peak share {fl / t / peak * 100:5.1f} %")
    print(f"{'feedback only (no net)':24s} {med(tf) * 1e6:6.3f} us   (variant=feedback: the loop without a network)")
    print(f"outside the pass: {(w - q) * 1e6:.3f} us a seed, {100 * (w - q) / w:.0f} % of the whole run; "
          f"whole / pass {w / q:.2f}x")

def _composite_step(variant, depth, width, steps, backend="kernel"):
    """(microseconds per step without lambda_min's samples, seconds per lambda_min sample)."""
    from lbexp.core import composite
    from lbexp.execution.simulate import prepare
    cfg = compose(["experiment=composite_authors", f"variant={variant}", f"network.depth={depth}",
                   f"network.width={width}", f"horizon={steps * 0.01:g}"])
    p = prepare(cfg)
    every = composite.lambda_every
    composite.lambda_every = lambda n: n + 1            # two samples: at t = 0 and at the end
    try:
        run = host.simulate_composite if backend == "kernel" else composite.simulate
        run(p)
        t = time.perf_counter()
        raw = run(p)
        wall = time.perf_counter() - t
    finally:
        composite.lambda_every = every
    if variant != "comp_composite":
        return wall / steps * 1e6, 0.0
    G = np.eye(len(p.theta0)) * 1.5
    from lbexp.core.compiled import composite_loop
    P = G.shape[0]
    bufs = [np.zeros((P, P))] + [np.zeros(P) for _ in range(3)]
    composite_loop.lambda_min(G, *bufs)
    t = time.perf_counter()
    composite_loop.lambda_min(G, *bufs)
    lam = time.perf_counter() - t
    return (wall - 2 * lam) / steps * 1e6, lam if raw.status == 0 else math.nan


def bench_composite(n_seeds=100):
    n_seeds, k = seeds(n_seeds), times(3)
    print(f"## composite: the composite Lb-DNN's Euler step, kernel, median of {k} ({_clock()})")
    for depth, width, steps in ((5, 5, many(2000)), (10, 10, many(100))):
        comp = [_composite_step("comp_composite", depth, width, steps) for _ in range(k)]
        trad = [_composite_step("comp_traditional", depth, width, steps)[0] for _ in range(k)]
        c, lam = med([x for x, _ in comp]), med([y for _, y in comp])
        print(f"{depth:2d} x {width:<2d} composite {c:9.1f} us/step   traditional {med(trad):7.1f} us/step   ratio "
              f"{c / med(trad):6.1f}x   lambda_min(Gamma) {lam * 1e3:7.1f} ms a sample (about 21 a run)")
    ref = _composite_step("comp_composite", 5, 5, many(100), backend="reference")[0]
    ker = med([_composite_step("comp_composite", 5, 5, many(2000))[0] for _ in range(k)])
    print(f" 5 x 5  reference {ref:9.1f} us/step   kernel {ker:7.1f} us/step   ratio {ref / ker:6.0f}x")
    with tempfile.TemporaryDirectory() as d:
        wall = _cli(["run", "--multirun", "experiment=composite_main", f"seed=range(0,{n_seeds})", *SHORT_RUN,
                     "--store", f"{d}/runs", "-q"], d)
        print(f"experiment=composite_main, {n_seeds} seeds x 5 arms, 2 workers: {wall:.0f} s from the command to the "
              "last record")


# section -> (its function, what it measures: --help prints these)
SECTIONS = {
    "profile": (bench_profile,
            'where one right-hand-side evaluation of a real paper run goes, by ablation: the network (and, of it, '
            'the update law), the projection, the recording, and the rest (plant, control law, x), each the '
            'difference of wall_s / rhs_evals between runs that differ in that part'),
    "rhs": (bench_rhs,
            'microseconds per right-hand-side evaluation, compiled kernel vs numpy reference; then per evaluation '
            "and seed over whole runs, seed-batched kernel vs single-seed, and the share of the core's "
            'double-precision peak that each reaches'),
    "net": (bench_net,
            "one right-hand-side evaluation with the network pass applying phi and phi' lane by lane through "
            'memory (as before simd.act_block) vs in registers (act_block), alternated'),
    "weights": (bench_weights,
            "an RK4 step's passes over the weights, as loops (the kernel before weights.py) vs the vector code "
            'that replaced them'),
    "sim": (bench_sim,
            'milliseconds per full paper simulation (10 s) at the default solver and at RK4 dt = 1e-4'),
    "overhead": (bench_overhead,
            'per-run cost outside the simulation: composition, pickling, store writes'),
    "sweep": (bench_sweep,
            'runs per minute of `lbexp run --multirun` on 2 workers, paper configuration, and the wall time that '
            'is not simulation'),
    "memory": (bench_memory,
            'peak resident memory of one run and of 100- and 500-run sweeps (flat if records stream), and the '
            'marginal non-simulation cost of a run in a long sweep'),
    "table1": (bench_table1,
            'the Table I experiment at 30 seeds (210 runs, 2 workers) from the command to the last record stored: '
            'seed-batched and single-seed with warm caches, batched with the compile caches empty '
            '(LBEXP_KERNEL_DIR and NUMBA_CACHE_DIR pointed at fresh directories) and batched at 100 seeds; and '
            'how much CPU time the hypervisor took meanwhile (steal time in /proc/stat: on these shared 2-vCPU '
            "machines it reaches 30 % when both cores are busy, and a sweep's wall time follows it)"),
    "compile": (bench_compile,
            'the one-time compilation: a first run on empty caches, a new network shape, a new activation, and '
            'the same run with everything cached'),
    "startup": (bench_startup,
            '`lbexp --help`, `lbexp ls` and `lbexp verify` on a 1000-run store, in fresh processes, beside '
            '`python -c pass`'),
    "batch": (bench_batch,
            "where the seed-batched kernel's time goes: its network pass and an RK4 stage's pass over the weights "
            "(at 160 and at 670 weights) per seed, against the single-seed kernel's"),
    "ladder": (bench_ladder,
            'the attribution ladder at 100 seeds and its report with --select 10, warm caches, from the command '
            'to the report written, and the per-run wall that is not simulation'),
    "factorial": (bench_factorial,
            "the authors' factorial (experiment=authors_factorial) at 10 seeds and its report, warm caches, from "
            'the command to the report written'),
    "resnet": (bench_resnet,
            'experiment=resnet_main at 10 seeds and its report, warm caches, from the command to the report '
            'written'),
    "composite": (bench_composite,
            "the composite Lb-DNN's loop (law.kind=composite, Gamma a P x P state): microseconds per Euler step "
            "at 5 x 5 (P = 157) and at the code's 10 x 10 (P = 1062), beside the traditional law's step (Gamma = "
            "I) and, at 5 x 5, the numpy reference; lambda_min(Gamma)'s sampling apart; then "
            'experiment=composite_main at 100 seeds (500 runs, 2 workers, warm caches) from the command to the '
            'last record'),
    "roofline": (bench_roofline,
            'per evaluation and seed, as a share of peak: the batched whole run, its network pass inside a '
            'minimal loop, and the loop alone (the whole run around a null pass); the loss outside the pass'),
}

def usage():
    """--help: the module's docstring, then each section and what it measures, from SECTIONS."""
    import textwrap
    out = [__doc__.strip(), ""]
    for name, (_, what) in SECTIONS.items():
        out += textwrap.wrap(what, 100, initial_indent=f"{name + ':':11s}", subsequent_indent=" " * 11)
    return "\n".join(out)


if __name__ == "__main__":
    if {"-h", "--help"} & set(sys.argv[1:]):
        raise SystemExit(print(usage()))
    unknown = [a for a in sys.argv[1:] if a not in SECTIONS]
    if unknown:  # checked before anything runs: a typo at the end of the list must not cost the sections before it
        raise SystemExit(f"error: no section {unknown[0]!r} (allowed: {', '.join(SECTIONS)})")
    for name in sys.argv[1:] or SECTIONS:
        SECTIONS[name][0]()
        print()
