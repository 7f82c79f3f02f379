"""The host side of the compiled loops: what runs in Python around kernel.py and batched.py.

A loop is compiled numba code that never returns to Python until it ends. This module gets it
ready and runs it: it packs a Problem's scalars (FPAR, IPAR), allocates the arrays the loop
fills, binds the cached loop and network pass for the Problem's plant and shape (or compiles a
Plant built in Python in this process), and runs the loop in a thread so that a Ctrl-C, a
SIGTERM or request_halt() can stop it at its next HALT_POLL step. simulate(p) and
simulate_batch(problems, B) return the RawResults closed_loop.simulate would, bit for bit
(tests/test_kernel.py, tests/test_batch.py).
"""

import threading
import time

import numpy as np

from .. import plants, resnet
from ..closed_loop import INTERRUPTED, OK, RawResult, n_samples, n_snaps, sat_threshold, snap_every, traj_columns
from . import bounds, calls, codegen, jitcache
from . import composed as composed_pass
from .scalars import FPAR, IPAR
from .simd import VECTOR_CODES

_halting = False        # set by request_halt(): this process stops every run, now and later


def request_halt():
    """Stop the run in progress and refuse later ones (a pool worker's SIGINT / SIGTERM handler:
    its sweep is stopping). Safe to call from a signal handler."""
    global _halting
    _halting = True


def _run_halting(fn, args, halt):
    """fn(*args) in a thread (the loops release the GIL), so that this thread can take a Ctrl-C,
    a SIGTERM (the CLI makes it a KeyboardInterrupt) or request_halt() and tell the loop to
    stop: a compiled loop never returns to Python by itself. KeyboardInterrupt if it was stopped."""
    out, err = [], []

    def target():
        try:
            out.append(fn(*args))
        except BaseException as exc:            # a user plant's raise surfaces here: re-raised below
            err.append(exc)
    th = threading.Thread(target=target, name="lbexp-kernel", daemon=True)
    th.start()
    try:
        while th.is_alive():
            th.join(0.02)
            if _halting:
                halt[0] = 1
    except KeyboardInterrupt:
        halt[0] = 1
        th.join()
        raise
    if err:
        raise err[0]
    if out[0][0] == INTERRUPTED:
        raise KeyboardInterrupt
    return out[0]


def _run_plant(plant, fn, args, halt):
    """_run_halting, with a user plant's raise inside the loop (calls.PlantError) replayed here, in
    Python, so that the user sees their own exception and its traceback."""
    try:
        return _run_halting(fn, args, halt)
    except calls.PlantError as exc:
        which, t, x = exc.args
    name = ("f", "xd", "xd_dot")[which]         # replayed outside the except: no chained PlantError
    out = np.zeros(plant.n)
    # plain Python, its jitted helpers bounds-checked: a write past `out` raises the user's
    # IndexError, where the compiled function would write past it unchecked (bounds.py)
    fn = bounds.in_python(getattr(plant, name))
    if which == 0:
        fn(x, out)
    else:
        fn(t, out)
    raise RuntimeError(f"the plant's {name} raised in the compiled loop at t = {t!r}, x = {list(x)!r}, "
                       "but not when called again there")


# Whether the batched loop writes the weights' update in the backward pass (fusion.fuse_mode):
# the same bits either way; off only to measure it (benchmarks/bench.py profile)
FUSE = True


def weights_fixed(p):
    """Whether theta_hat provably never moves in Problem p, so that the loops may skip its passes:
    no network (network.enabled=false), or Gamma = 0 throughout with a bounded activation (tanh,
    sigmoid: every neuron's value finite, so dth = Phi'^T (0 e) is +-0 wherever e is finite); and
    no weight is -0.0, the one value that adding +-0 can change (-0 + 0 = +0)."""
    bounded = p.act_code in VECTOR_CODES
    no_minus_zero = not np.any((p.theta0 == 0.0) & np.signbit(p.theta0))
    return no_minus_zero and (not p.net_on or (bounded and not np.any(p.gamma_values != 0.0)))


def simulate(p):
    """Integrate Problem `p` with the single-seed loop (kernel.py); RawResult with wall_s of the
    loop alone."""
    n, m = p.plant.n, p.plant.m
    traj = np.full((n_samples(p), len(traj_columns(n, m))), np.nan)
    sums, counts = np.zeros((3, 2, m)), np.zeros(2)
    gen, sizes, buf = _net_pass(p)
    fpar, ipar = params(p)
    halt = np.zeros(1, dtype=np.int64)
    snap, diag = np.full((n_snaps(p), p.theta0.shape[0]), np.nan), np.zeros(2)
    args = (sizes, p.bias, p.x0, p.theta0, p.masks, p.sched, p.gamma_values, p.gamma_steps, fpar, ipar, buf, traj,
            sums, counts, halt, snap, diag, p.noise)
    fn, args = bind(p, args, 1, jitcache.net_task(gen), lambda: jitcache.pass_address(gen))
    t0 = time.perf_counter()
    status, stop, mau, ps, rs, ov, ev, x, th, ef = _run_plant(p.plant, fn, args, halt)
    wall = time.perf_counter() - t0
    return RawResult(int(status), int(stop), sums, counts, float(mau), int(ps), int(rs), float(ov), int(ev), x, th,
                     float(ef), traj, wall, snap, diag[0], int(diag[1]))


def simulate_composite(p):
    """Integrate Problem `p` of the composite family (p.law set) with its compiled loop
    (composite_loop.py); the RawResult composite.simulate gives, with wall_s of the loop alone."""
    from .. import composite
    from . import composite_loop
    n, m, law = p.plant.n, p.plant.m, p.law
    sizes = np.array(p.sizes, dtype=np.int64)
    traj = np.full((n_samples(p), len(composite.columns(n, m))), np.nan)
    sums, counts = np.zeros((3, 2, m)), np.zeros(2)
    snap = np.full((n_snaps(p), p.theta0.shape[0]), np.nan)
    x, th = p.x0.copy(), p.theta0.copy()
    ints, floats = np.zeros(6, dtype=np.int64), np.zeros(4)
    lam = np.full(composite.LAMBDA_SAMPLES + 2, np.nan)
    halt = np.zeros(1, dtype=np.int64)
    args = (plants.code(p.plant), p.x0, p.theta0, sizes, composite.offsets(tuple(int(s) for s in p.sizes)), p.act_code,
            law.kind, law.gamma0, law.kappa0, law.beta0, law.k_theta, law.alpha2, law.alpha3, law.kf,
            law.power, law.gamma_first, law.fhat_lag, p.net_on, p.alpha, p.ke, p.ks, p.theta_bar, p.dt, p.n_steps,
            p.record_every, p.transient_steps, p.max_state, p.noisy, p.noise, p.uncertain, p.prm, p.dist_kind,
            p.dist_amp, p.dist_start, p.dist_freq, p.u_max, snap_every(p), composite.lambda_every(p.n_steps),
            traj, snap, sums, counts, x, th, ints, floats, lam, halt)
    jitcache.note_compile(composite_loop.run, "the composite loop", 15)
    _compile_task(composite_loop.run, args)()       # numba compiles or loads its cache before the clock starts
    t0 = time.perf_counter()
    _run_halting(_returning(composite_loop.run), args, halt)
    wall = time.perf_counter() - t0
    status, stop, ps, rs, itmax, n_lam = (int(v) for v in ints)
    if status == INTERRUPTED:
        raise KeyboardInterrupt
    mau, ov, gmax, ef = (float(v) for v in floats)
    extra = composite.diagnostics(law.kind == composite.COMPOSITE, gmax, itmax, lam[:n_lam], status)
    return RawResult(status, stop, sums, counts, mau, ps, rs, ov, stop, x, th, ef, traj, wall, snap, 0.0, 0, extra)


def composed(p):
    """Whether Problem p's network pass is a composed one (composed.py): a network.arch other than
    dense, or the transposed gradient (deviation.grad_transposed), which the dense pass lacks."""
    return p.arch != resnet.DENSE or p.transposed


def _net_pass(p):
    """(the generated pass's module, the layer sizes the loop sees, its scratch buffer) for Problem p."""
    if not composed(p):
        return jitcache.module(p.sizes, p.act_code, p.slope_lag), p.sizes, np.zeros(codegen.buffer_size(p.sizes))
    gen = jitcache.composed_module(p.sizes, p.act_code, p.slope_lag, p.blocks, p.arch, p.transposed)
    sizes = np.array(resnet.flat_sizes(p.sizes, p.blocks), dtype=np.int64)
    return gen, sizes, np.zeros(composed_pass.buffer_size(p.sizes, p.blocks))


def params(p, lanes=None):
    """(fpar, ipar): Problem p's scalars as the loops take them (FPAR, IPAR); for a batch, `lanes`
    are its Problems, whose weights are fixed only if every lane's are (theta0 differs by seed)."""
    fixed = all(weights_fixed(q) for q in (lanes or [p]))
    derived = {"sat_threshold": sat_threshold(p.act_code), "net_on": int(p.net_on), "snap_every": snap_every(p),
               "fixed": int(fixed), "fuse": int(FUSE)}
    fpar = np.array([float(derived[k] if k in derived else getattr(p, k)) for k in FPAR] + list(p.prm))
    ipar = np.array([int(derived[k] if k in derived else getattr(p, k)) for k in IPAR], dtype=np.int64)
    return fpar, ipar


def bind(p, args, B, net_task, net_address):
    """(loop, its arguments) ready to run for Problem p: the cached loop (single-seed, or batched
    over B lanes) for the built-in plants, or the one for user plants with the address of p's
    plant functions (jitcache.plant_address), compiled or loaded, with the network pass's address
    and the plant code before `args`. Raises KeyboardInterrupt if this process is halting.

    The loop, the network pass (net_task) and a plant.target's functions compile or load under
    their own locks, side by side when two workers start on a cold cache; the address is typed as
    an int before it exists."""
    plant_code = plants.code(p.plant)
    user = plant_code < 0
    if user and (p.plant.order != 1 or p.plant.nominal):
        raise ValueError("a user plant is first order and has no parameters (plants/base.py)")
    mod = jitcache.loop(B, user)
    fn = mod.simulate_user if user else mod.simulate_builtin
    tasks = [net_task, jitcache.loop_task(mod, fn.__name__, _compile_task(fn, (0, max(plant_code, 0)) + args))]
    target = jitcache.user_module(p.plant) if user else None     # None too for a Plant built in Python
    if target is not None:
        tasks.append(jitcache.plant_task(target))
    jitcache.build(tasks)
    if user:
        plant_code = jitcache.plant_address(p.plant, target)
    if _halting:
        raise KeyboardInterrupt
    return fn, (net_address(), plant_code) + args


def _compile_task(fn, args):
    """An action for jitcache.build: compile fn for the types of args unless already compiled.

    Run before the loop starts, so wall_s excludes JIT."""
    from numba import typeof
    sig = tuple(typeof(a) for a in args)

    def action():
        if sig not in fn.overloads:
            fn.compile(sig)
    return action


def aligned(a):
    """A copy of `a`, flattened, starting on a 64-byte boundary."""
    a = np.ascontiguousarray(a, dtype=float).ravel()
    raw = np.empty(a.size + 8)
    off = (-raw.ctypes.data % 64) // 8
    out = raw[off:off + a.size]
    out[:] = a
    return out


# What may differ between the Problems of one batch (the rest must be equal)
PER_SEED = ("theta0", "theta0_norm", "masks", "theta_bar", "x0", "noise")


def batchable(a, b):
    """Whether Problems a and b can share a batch: equal in everything but PER_SEED."""
    for name in a.__dataclass_fields__:
        if name in PER_SEED:
            continue
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, np.ndarray):
            if not np.array_equal(va, vb):
                return False
        elif name == "plant":
            if va.name != vb.name:
                return False
        elif va != vb:
            return False
    return a.masks.shape == b.masks.shape and a.theta0.shape == b.theta0.shape


def simulate_batch(problems, B):
    """Integrate up to B batchable Problems at once with the batched loop (batched.py);
    [RawResult], each with wall_s the batch's loop wall divided by the number of problems. Lanes
    past len(problems) carry a copy of the last one, whose results are discarded."""
    m = len(problems)
    if not 1 <= m <= B:
        raise ValueError(f"a batch of {B} lanes cannot carry {m} problems")
    lane_p = list(problems) + [problems[-1]] * (B - m)
    p = problems[0]
    for q in problems[1:]:
        if not batchable(p, q):
            raise ValueError("problems of one batch differ in more than their seed")
    n = p.plant.n
    sizes = p.sizes
    P = p.theta0.shape[0]
    ns, nc = n_samples(p), len(traj_columns(n))
    traj = np.full((B, ns, nc), np.nan)
    sums, counts = np.zeros((B, 3, 2, n)), np.zeros((B, 2))
    theta0 = aligned(np.stack([q.theta0 for q in lane_p], axis=1))
    masks = aligned(np.stack([q.masks for q in lane_p], axis=-1))
    theta_bar = np.array([q.theta_bar for q in lane_p])
    x0 = np.array([q.x0 for q in lane_p], dtype=float)
    fpar, ipar = params(p, lane_p)
    buf = aligned(np.zeros(codegen.batch_buffer_rows(sizes) * B))
    halt = np.zeros(1, dtype=np.int64)
    ires, fres = np.zeros((B, 5), dtype=np.int64), np.zeros((B, 5))
    x_out, th_out = np.zeros((B, n)), np.zeros(P * B)
    ns_ = n_snaps(p)
    snap = np.full(ns_ * P * B, np.nan)
    args = (p.sizes, p.bias, x0, theta0, masks, p.sched, theta_bar, p.gamma_values, p.gamma_steps, fpar, ipar, buf, traj,
            sums, counts, halt, ires, fres, x_out, th_out, snap, np.stack([q.noise for q in lane_p]))
    fn, args = bind(p, args, B, jitcache.netb_task(jitcache.batch_module(sizes, p.act_code, B)),
                    lambda: jitcache.netb_address(sizes, p.act_code, B))
    t0 = time.perf_counter()
    _run_plant(p.plant, _returning(fn), args, halt)
    wall = time.perf_counter() - t0
    if (ires[:m, 0] == INTERRUPTED).any():
        raise KeyboardInterrupt
    th_lanes = th_out.reshape(P, B)
    snaps = snap.reshape(ns_, P, B)
    return [RawResult(int(ires[s, 0]), int(ires[s, 1]), sums[s], counts[s], float(fres[s, 0]), int(ires[s, 2]),
                      int(ires[s, 3]), float(fres[s, 1]), int(ires[s, 4]), x_out[s].copy(),
                      np.ascontiguousarray(th_lanes[:, s]), float(fres[s, 2]), traj[s], wall / m,
                      np.ascontiguousarray(snaps[:, :, s]), float(fres[s, 3]), int(fres[s, 4]))
            for s in range(m)]


def _returning(fn):
    """fn as _run_halting wants it: returning a tuple whose first entry is a status."""
    def call(*args):
        fn(*args)
        return (OK,)
    return call
