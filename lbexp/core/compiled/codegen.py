"""Source text of the network pass, specialised to one network shape, and of the loops binding it.

Why generate code: with layer widths known when the code is written, each block of up to 8
output columns of a layer lives in local variables, loops have fixed trip counts and the
arrays are indexed at constant offsets, so LLVM keeps the accumulators in vector registers
instead of walking width-10 loops with runtime bounds. The arithmetic is exactly that of the
reference (network.forward / grad_e_phi): every sum is taken in the same order, so the two
agree to the last bit wherever the dynamics let them. This module only writes text;
jitcache.py compiles and caches it.

The generated module (source) defines, for sizes L_0 .. L_{k+1} and one activation:
- net(th, dims, buf, masks, mi, delta0, out, dth, backward): with dims = the layer sizes, the
  input layer x_a in buf[0:L_0] and the masks R_j = masks[mi], the forward pass (out = Phi) and,
  unless backward is 0, the backward pass dth = Phi'^T delta0. buf (length buffer_size(sizes))
  holds the masked layer values from 0, phi' from A = sum(sizes), two delta vectors from 2A and
  2A + W (W the widest layer) and, for the activations computed lane by lane, the vector tanh's
  output from 2A + 2W.
- net_c: the same with a C signature (jitcache.NET_C_SIG: pointers and the masks' shape), which
  jitcache compiles as a numba cfunc; the loop calls it through its address.
Two more do not depend on the shape: loop_source (kernel._simulate bound to the built-in plants, or
to any user plant by address); user_source gives one plant.target's functions that address.

The text carries the fingerprint of lbexp.core's sources (numba_cache.fingerprint): numba keys
its cache on the generated file alone, so without it an upgraded kernel.py, or an edited plant
the loop inlines, would be served from a stale cache.
"""

import hashlib

from .. import network
from ..numba_cache import fingerprint
from .simd import VECTOR_CODES, lanes_for

BLOCK = 8            # columns kept in registers at once (one AVX-512 vector, two AVX2)
UNROLL_MAX = 16      # layers up to this width are unrolled; wider ones loop over blocks
# the arguments of kernel._simulate after the plant, network and sum functions and plant_code
SIM_ARGS = ("sizes, bias, x0, theta0, masks, sched, gamma_values, gamma_steps, fpar, ipar, buf, traj, sums, counts, halt, "
            "snap, diag, noise")
# the same of batched._simulate, before B
BSIM_ARGS = ("sizes, bias, x0, theta0, masks, sched, theta_bar, gamma_values, gamma_steps, fpar, ipar, buf, traj, sums, "
             "counts, halt, ires, fres, x_out, th_out, snap, noise")


def layer_starts(sizes):
    """Start of each layer's values in the acts / dphis buffers."""
    out, acc = [], 0
    for s in sizes:
        out.append(acc)
        acc += s
    return out


# phi and phi' of each activation (activations.act / dact, expression for expression), from
# z and t = tanh of the block's scaled pre-activation (simd.act_block, simd.tanh8);
# tests/test_codegen.py checks the generated pass against the reference bit for bit for every
# activation.
ACT = {
    0: ("{z}", "t", "1.0 - t * t", None),
    1: ("0.5 * {z}", "0.5 * (1.0 + t)", "a * (1.0 - a)", None),
    2: ("0.5 * {z}", "max({z}, 0.0) + np.log1p(np.exp(-abs({z})))", "0.5 * (1.0 + t)", None),
    3: ("0.5 * {z}", "{z} * sg", "sg + {z} * sg * (1.0 - sg)", "0.5 * (1.0 + t)"),
}


def _forward_block(j, La, Lb, base, ain, aout, c0, w, hidden, code, ind, A, zb, vector_activation, store_phi=False):
    """Columns c0 .. c0 + w - 1 of layer j: z = V_j^T acts_j summed over rows in order, then phi.

    store_phi: leave the unmasked phi in the phi' slots (the authors' slope point, _slope_lag_layer)."""
    p = " " * ind
    lines = [p + " = ".join(f"z{k}" for k in range(w)) + " = 0.0",
             p + f"for a in range(dims[{j}]):     # = {La}; a runtime bound keeps the loop rolled",
             p + f"    v = buf[{ain} + a]",
             p + f"    r = {base} + a * {Lb} + {c0}"]
    lines += [p + f"    z{k} += th[r + {k}] * v" for k in range(w)]
    if not hidden:
        return lines + [p + f"out[{c0} + {k}] = z{k}" for k in range(w)]
    scaled, act, dact, sg = ACT[code]
    # one vector tanh over the block; lanes past w carry 0.0 and are never read
    if vector_activation and code in VECTOR_CODES:   # phi and phi' from t alone: the block stays in registers
        zs = [scaled.format(z=f"z{k}") for k in range(w)] + ["0.0"] * (BLOCK - w)
        return lines + [p + f"act_block(buf, {aout}, {A + aout}, masks, mi, {j}, {c0}, {code}, {w}, " + ", ".join(zs) + ")"]
    lanes = lanes_for(w)
    zs = [scaled.format(z=f"z{k}") for k in range(w)] + ["0.0"] * (lanes - w)
    lines.append(p + f"tanh{lanes}(buf, {zb}, " + ", ".join(zs) + ")")
    for k in range(w):
        col = f"{c0} + {k}"
        lines.append(p + f"t = buf[{zb} + {k}]")
        if sg:
            lines.append(p + f"sg = {sg}")
        lines += [p + f"a = {act.format(z=f'z{k}')}",
                  p + f"m = masks[mi, {j}, {col}]",
                  p + f"buf[{aout} + {col}] = m * a",
                  p + (f"buf[{A + aout} + {col}] = a" if store_phi else
                       f"buf[{A + aout} + {col}] = m * ({dact.format(z=f'z{k}')})")]
    return lines


def _forward_layer(j, La, Lb, base, ain, aout, hidden, code, A, zb, vector_activation, slope_lag=False):
    lines = [f"    # layer {j}: V_{j} is {La} x {Lb} at theta[{base}:{base + La * Lb}]"]
    lag = slope_lag and hidden and j >= 1
    vector_activation = vector_activation and not lag
    full, rest = divmod(Lb, BLOCK)
    if Lb > UNROLL_MAX and full > 1:
        lines.append(f"    for c0 in range(0, {full * BLOCK}, {BLOCK}):")
        lines += _forward_block(j, La, Lb, base, ain, aout, "c0", BLOCK, hidden, code, 8, A, zb, vector_activation, lag)
        starts = [full * BLOCK] if rest else []
    else:
        starts = list(range(0, Lb, BLOCK))
    for c0 in starts:
        lines += _forward_block(j, La, Lb, base, ain, aout, c0, min(BLOCK, Lb - c0), hidden, code, 4, A, zb,
                                vector_activation, lag)
    if lag:
        lines += _slope_lag_layer(j, Lb, base, aout, A)
    return lines


def _slope_lag_layer(j, Lb, base, aout, A):
    """deviation.dphi_point: phi' of hidden layer j+1 taken at V_j^T (R_j phi_{j+1}) instead of at its
    pre-activation, as the authors' blockgrads files do (sech2 evaluated after phi is overwritten);
    network.forward's slope_lag, operation for operation. The unmasked phi_{j+1} sits in the phi'
    slots (store_phi), the points go through the first delta vector, free during the forward pass."""
    Atot2 = 2 * A
    return [f"    # layer {j}: the authors' slope point",
            f"    for c in range({Lb}):",
            "        s = 0.0",
            f"        for a in range(dims[{j}]):",
            f"            s += th[{base} + a * {Lb} + c] * (masks[mi, {j - 1}, a] * buf[{A + aout} + a])",
            f"        buf[{Atot2} + c] = s",
            f"    for c in range({Lb}):",
            f"        s = buf[{Atot2} + c]",
            f"        buf[{A + aout} + c] = masks[mi, {j}, c] * dact(CODE, s, act(CODE, s))"]


def _backward_layer(j, La, Lb, base, ain, dcur, dnext, first, A):
    """dth rows of V_j = acts_j delta^T; delta_{j-1} = phi'_j * (V_j delta) summed over columns in order.

    delta lives in locals d0.. when the layer is narrow, else in the buffer at `dcur`
    (an expression "array[offset + " that the index completes).
    """
    small = Lb <= UNROLL_MAX
    if first:
        dcur = "delta0["
    lines = [f"    # layer {j} backward"]
    if small:
        lines += [f"    d{b} = {dcur}{b}]" for b in range(Lb)]
        prod = [f"d{b}" for b in range(Lb)]
    lines += [f"    for a in range(dims[{j}]):         # = {La}",
              f"        v = buf[{ain} + a]",
              f"        r = {base} + a * {Lb}"]
    if small:
        lines += [f"        dth[r + {b}] = v * {prod[b]}" for b in range(Lb)]
    else:
        lines += [f"        for b in range({Lb}):",
                  f"            dth[r + b] = v * {dcur}b]"]
    if j > 0:
        lines += ["        acc = 0.0"]
        if small:
            lines += [f"        acc += th[r + {b}] * {prod[b]}" for b in range(Lb)]
        else:
            lines += [f"        for b in range({Lb}):",
                      f"            acc += th[r + b] * {dcur}b]"]
        lines.append(f"        {dnext}a] = buf[{A + ain} + a] * acc")
    return lines


def _loop_call(plant_fns, B):
    """(import line, argument list, body line) of a generated loop: kernel._simulate for one seed,
    batched._simulate for B > 1 (B a constant of the compiled code: every lanes.py vector's width)."""
    if B == 1:
        return ("from lbexp.core.compiled import kernel", SIM_ARGS,
                f"    return kernel._simulate({plant_fns}, net, plant_code, {SIM_ARGS})")
    return ("from lbexp.core.compiled import batched", BSIM_ARGS,
            f"    batched._simulate({plant_fns}, net, plant_code, {BSIM_ARGS}, {B})")


def user_source(target, user_file_digest, n):
    """A module holding one user plant's three functions (plant.target) behind one C entry point,
    plant_c(which, t, x, out) -> 0, or 1 if the function raised (jitcache.PLANT_C_SIG): which 0 is
    f(x, out), 1 x_d(t, out), 2 its derivative; x and out hold n doubles.

    Why an entry point, not a loop per plant: every user plant then runs in one shared loop
    (loop_source(user=True)), which calls it by address (calls.plant_f), so a new plant costs the
    compilation of its own functions (about a second), not of a closed loop. numba keys its cache
    on this file alone, so the text carries the digest of the user's plant file: edit that file and a
    new module (and a fresh compilation) follows.
    """
    mod_name, _, attr = target.partition(":")
    get = f"getattr(importlib.import_module({mod_name!r}), {attr!r})" if attr else \
        f"importlib.import_module({mod_name!r})"
    lines = [f'"""Generated by lbexp.core.compiled.codegen for the plant {target}; do not edit."""',
             f"# sources: {fingerprint()}; plant file: {user_file_digest}", "", "import importlib", "",
             "from numba import carray", "", "from lbexp.core.compiled.bounds import checked", "",
             f"_plant = {get}", "# bounds-checked copies: a write past out is an IndexError, not a crash (bounds.py)",
             "_f, _xd, _xd_dot = checked(_plant.f), checked(_plant.xd), checked(_plant.xd_dot)",
             "", ""] + plant_entry(n)
    return "\n".join(lines) + "\n"


def plant_entry(n):
    """The lines of plant_c (user_source) for a state of n entries, calling the globals _f, _xd, _xd_dot
(the plant's functions, bounds-checked: bounds.checked).

    A raise cannot cross a C entry point, so it becomes the return value 1; the loop then raises
    calls.PlantError and the host replays the call in Python for the user's own exception."""
    return ["def plant_c(which, t, x, out):",
            f"    xa, oa = carray(x, ({n},)), carray(out, ({n},))",
            "    try:",
            "        if which == 0:",
            "            _f(xa, oa)",
            "        elif which == 1:",
            "            _xd(t, oa)",
            "        else:",
            "            _xd_dot(t, oa)",
            "    except Exception:  # noqa: BLE001 (any raise: the host replays it for the real one)",
            "        return 1",
            "    return 0"]


# compiling a generated network pass of L lines takes about L * (a + b L) seconds, fitted at
# depth 7 to 56, width 10 (434 to 3227 lines, 3.9 to 52 s) on a 2.x GHz core: an estimate for
# what lbexp tells a user before a long compilation, never a measurement
COMPILE_A, COMPILE_B = 7.3e-3, 2.8e-6


def compile_seconds(lines):
    return lines * (COMPILE_A + COMPILE_B * lines)


def delta_starts(sizes):
    """Where net() keeps its two delta vectors in buf: layer j's backward pass (counted from the last,
    i = 0) writes delta_{j-1} into the (i % 2)-th and reads the other."""
    return 2 * sum(sizes), 2 * sum(sizes) + max(sizes)


def first_hidden_delta(sizes):
    """Start in buf of hidden layer 1's delta as net()'s backward pass leaves it (the last it writes,
    at i = number of layers - 2): what a composed pass carries to the block's input (composed.py)."""
    return delta_starts(sizes)[(len(sizes) - 3) % 2]


def buffer_size(sizes):
    """Length of net()'s scratch buffer: layer values, phi', two delta vectors, a vector tanh's output."""
    return 2 * sum(sizes) + 2 * max(sizes) + 8


def source(sizes, code, vector_activation=True, slope_lag=False):
    """Python source of the specialised module for layer sizes `sizes` and activation `code`.

    vector_activation=False writes phi and phi' lane by lane for every activation, as the pass
    did before simd.act_block (same bits, slower): benchmarks/bench.py's `net` baseline.
    slope_lag: the authors' phi' evaluation point (deviation.dphi_point, _slope_lag_layer)."""
    sizes = tuple(int(s) for s in sizes)
    off = [int(o) for o in network.offsets(sizes)]
    P = off[-1]
    A = layer_starts(sizes)
    Atot, W = sum(sizes), max(sizes)
    zb = 2 * Atot + 2 * W
    nl = len(sizes) - 1
    n = sizes[-1]
    lines = ['"""Generated by lbexp.core.compiled.codegen for sizes %s, activation code %d; do not edit."""' % (sizes, code),
             f"# sources: {fingerprint()}", "", "import numpy as np", "from numba import carray, njit", "",
             "from lbexp.core.compiled.simd import act_block, tanh2, tanh4, tanh8"] + \
            (["from lbexp.core.activations import act, dact"] if slope_lag else []) + ["",
             f"SIZES = {sizes}", f"CODE = {code}", f"P = {P}", "", "",
             "@njit(cache=True, error_model='numpy')",
             "def net(th, dims, buf, masks, mi, delta0, out, dth, backward):"]
    for j in range(nl):
        lines += _forward_layer(j, sizes[j], sizes[j + 1], off[j], A[j], A[j + 1], j + 1 < nl, code, Atot, zb,
                                vector_activation, slope_lag)
    bufs = tuple(f"buf[{d} + " for d in delta_starts(sizes))
    back = []
    for i, j in enumerate(range(nl - 1, -1, -1)):
        back += _backward_layer(j, sizes[j], sizes[j + 1], off[j], A[j], bufs[(i + 1) % 2], bufs[i % 2], i == 0,
                                Atot)
    # backward = 0: the forward pass alone (a run whose weights cannot move: rhs.rhs)
    lines += ["    if backward == 0:", "        return"] + back
    lines += ["", "", "def net_c(th, dims, buf, masks, m0, m1, m2, mi, delta0, out, dth, backward):",
              '    """net on raw pointers (jitcache.NET_C_SIG); jitcache.net_address compiles it as a cfunc."""',
              f"    net(carray(th, ({P},)), carray(dims, ({len(sizes)},)), carray(buf, ({buffer_size(sizes)},)),",
              f"        carray(masks, (m0, m1, m2)), mi, carray(delta0, ({n},)), carray(out, ({n},)), carray(dth, ({P},)), backward)"]
    return "\n".join(lines) + "\n"


def loop_source(B=1, user=False):
    """The shape-independent loop, single-seed or batched over B lanes: for the built-in plants
    (simulate_builtin, their functions inlined), or for every user plant (simulate_user, which
    calls the plant's plant_c at the address it gets as plant_code). One cached compilation per
    machine, lane count and kind."""
    fns = "calls.plant_f, calls.plant_xd, calls.plant_xd_dot" if user else "plants.f, plants.xd, plants.xd_dot"
    imp, args, body = _loop_call(fns, B)
    name = "simulate_user" if user else "simulate_builtin"
    what = ("the closed loop" if B == 1 else f"the batched closed loop, {B} lanes,") + \
        (" for user plants (plant.target)" if user else " for the built-in plants")
    lines = [f'"""Generated by lbexp.core.compiled.codegen: {what}; do not edit."""',
             f"# sources: {fingerprint()}", "", "from numba import njit", "",
             "from lbexp.core.compiled import calls" if user else "from lbexp.core import plants", imp, "", "",
             "@njit(cache=True, nogil=True, error_model='numpy')", f"def {name}(net, plant_code, {args}):",
             body]
    return "\n".join(lines) + "\n"


def loop_name(B=1, user=False):
    prefix = ("lbexp_uloop_" if user else "lbexp_loop_") if B == 1 else ("lbexp_buloop_" if user else "lbexp_bloop_")
    return prefix + hashlib.sha256(loop_source(B, user).encode()).hexdigest()[:16]


# --- the batched network pass: B seeds, one a lane (lanes.py) --------------------------------

def batch_buffer_rows(sizes):
    """Rows (each B doubles) of the batched pass's scratch: layer values, phi', two delta vectors."""
    return 2 * sum(sizes) + 2 * max(sizes)


def batch_source(sizes, code, B):
    """Python source of the batched pass for `sizes`, activation `code` and B lanes.

    netb(th, buf, masks, mo, delta0, out, w0, kth, P, Q, sc, gn, backward): every array lanes last
    (lanes.py), masks the flattened (periods, depth, width, B) array and mo the element offset of the
    mask in force; the input layer in buf rows 0 .. L_0 - 1. The backward pass (unless backward is
    0) writes the weights' update through P and Q as lanes.bwd_layer says, and ||dth||^2 into gn.
    The same operations per lane as source(sizes, code): a vector activation in lanes.fwd_layer,
    the others finished lane by lane here from ACT."""
    sizes = tuple(int(s) for s in sizes)
    off = [int(o) for o in network.offsets(sizes)]
    P, A = off[-1], layer_starts(sizes)
    Atot, W = sum(sizes), max(sizes)
    nl, n, width = len(sizes) - 1, sizes[-1], sizes[1]
    lines = ['"""Generated by lbexp.core.compiled.codegen: the batched pass for sizes %s, activation code %d, '
             '%d lanes; do not edit."""' % (sizes, code, B),
             f"# sources: {fingerprint()}", "", "import numpy as np", "from numba import carray, njit", "",
             "from lbexp.core.compiled.lanes import bwd_layer, fwd_layer", "",
             f"SIZES = {sizes}", f"CODE = {code}", f"B = {B}", f"P = {P}", "", "",
             "@njit(cache=True, error_model='numpy')",
             "def netb(th, buf, masks, mo, delta0, out, w0, kth, P, Q, sc, gn, backward):"]
    for j in range(nl):
        hidden = j + 1 < nl
        kind = 2 if not hidden else (0 if code in VECTOR_CODES else 1)
        lines.append(f"    fwd_layer(th, buf, masks, mo, out, {off[j]}, {sizes[j]}, {sizes[j + 1]}, {A[j]}, {A[j + 1]}, "
                     f"{Atot + A[j + 1]}, {j * width}, {code}, {kind}, {B})")
        if kind == 1:
            _, act, dact, sg = ACT[code]
            lines += [f"    for c in range({sizes[j + 1]}):",
                      f"        for l in range({B}):",
                      f"            ia, id_ = ({A[j + 1]} + c) * {B} + l, ({Atot + A[j + 1]} + c) * {B} + l",
                      "            z, t = buf[ia], buf[id_]"]
            if sg:
                lines.append(f"            sg = {sg}")
            lines += [f"            a = {act.format(z='z')}",
                      f"            m = masks[mo + ({j * width} + c) * {B} + l]",
                      "            buf[ia] = m * a",
                      f"            buf[id_] = m * ({dact.format(z='z')})"]
    drows = (2 * Atot, 2 * Atot + W)
    lines += ["    if backward == 0:", "        return"]
    for i, j in enumerate(range(nl - 1, -1, -1)):
        src, cur = ("delta0", 0) if i == 0 else ("buf", drows[i % 2])
        nxt = drows[(i + 1) % 2] if j > 0 else -1
        lines.append(f"    bwd_layer(th, buf, {src}, buf, w0, kth, P, Q, sc, gn, {off[j]}, {sizes[j]}, {sizes[j + 1]}, "
                     f"{A[j]}, {Atot + A[j]}, {cur}, {nxt}, {int(i == 0)}, {B})")
    nm = f"{len(sizes) - 2} * {width} * {B}"
    lines += ["", "", "def netb_c(th, buf, masks, n_masks, mo, delta0, out, w0, kth, P, Q, sc, gn, backward):",
              '    """netb on raw pointers (jitcache.NETB_C_SIG); compiled as a cfunc."""',
              f"    netb(carray(th, ({P * B},)), carray(buf, ({batch_buffer_rows(sizes) * B},)), "
              f"carray(masks, (n_masks * {nm},)), mo,",
              f"         carray(delta0, ({n * B},)), carray(out, ({n * B},)), carray(w0, ({P * B},)), "
              f"carray(kth, ({P * B},)), carray(P, ({P * B},)), carray(Q, ({P * B},)), carray(sc, (3,)), "
              f"carray(gn, ({B},)), backward)"]
    return "\n".join(lines) + "\n"
