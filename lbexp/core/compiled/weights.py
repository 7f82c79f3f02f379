"""The closed loop's passes over the weight vector, as explicit vector IR.

    rk4_stage(th, dth, kth, ths, c, first):  kth = dth if first else kth + 2 dth;
                                              ths = th + c dth;              returns ||ths||^2
    rk4_final(th, kth, dth, h6):              th = th + h6 (kth + dth);      returns ||th||^2
    euler_step(th, dth, dt):                  th = th + dt dth;              returns ||th||^2
    dot(a, b):                                                               returns a^T b
    remove(dth, th, c):                       dth = dth - th c       (the projection's step)
    scale(th, c):                             th = c th;                     returns ||th||^2
                                              (the discrete projection: back onto the ball)
    empty(n):                                 a vector for them, on a cache-line boundary

All arrays are C-contiguous float64 vectors of one length, that of the first (the loop
allocates them so; the length is not checked); any other layout is a typing error.

Why fused, and why IR: written as loops, each update and the sum of squares after it were two
passes over the 670 weights, about a quarter of an evaluation (the update alone took 2-4x what
its loads and stores need); LLVM will not fuse them itself, and when the sum is written inside
the update loop its vectorisers do not pack it, because the sum's order is fixed (below) and
reassociating it is not allowed. So the blocks of 32 weights are written here as four explicit
8-lane vectors, with a masked last block (`python benchmarks/bench.py weights` compares the two).

dot and remove, the projection's two passes, are written the same way so that every pass over
the weights has one definition. That did not measurably change what the projection costs where
it acts, so that cost is not in their arithmetic.

Same bits as the loops they replace, by construction: each weight's arithmetic is the loop's,
operation for operation (a multiply and an add, never a fused multiply-add), and the terms of a
sum go to lane i mod 32 in increasing i and are combined by projection.combine's tree, exactly
as projection.dot (the reference) sums them. Lanes past the end of the vector load zeros and
add +0.0, which leaves every lane as it was: a lane starts at +0.0, so in round-to-nearest it
is never -0.0, the one value that adding +0.0 would change.
tests/test_weights.py checks each function against numpy's elementwise arithmetic and
projection.dot bit for bit at every length mod 32, and with infinities and NaNs.

Why empty(): numba aligns arrays to 32 bytes (numpy to 16), so an 8-lane access (64 bytes)
usually spans two cache lines, which the core pays as two accesses; on 64-byte boundaries an
RK4 stage took about two thirds of the time (benchmarks/results/2026-12-15.md). Alignment changes no bits:
the lanes of a sum are fixed by the index, not the address.
"""

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .. import projection

W = 8                      # lanes of one vector
BLOCK = projection.LANES   # weights per block: the 32 lanes of the sum, as four vectors
assert BLOCK % W == 0

_F64 = ir.DoubleType()
_VT = ir.VectorType(_F64, W)
_I1 = ir.IntType(1)
_I32 = ir.IntType(32)
_MASK = ir.VectorType(_I1, W)


def _masked(builder, kind):
    mod = builder.module
    pty = _VT.as_pointer()
    if kind == "load":
        fnty = ir.FunctionType(_VT, [pty, _I32, _MASK, _VT])
    else:
        fnty = ir.FunctionType(ir.VoidType(), [_VT, pty, _I32, _MASK])
    return cgutils.get_or_insert_function(mod, fnty, f"llvm.masked.{kind}.v{W}f64.p0")


def _fused(context, builder, sig, args, n_arrays, reads, body):
    """IR for: for each 8-lane vector of each block of 32 weights, load the arrays numbered in
    `reads`, body(builder, vectors, splatted scalars) -> ({array number: vector to store}, vector
    to add into the lanes, or None); returns the lanes' combined sum (None if nothing is summed)."""
    arrays = [context.make_array(ty)(context, builder, v) for ty, v in zip(sig.args[:n_arrays], args[:n_arrays])]
    data = [a.data for a in arrays]
    scalars = [_splat(builder, v) for v in args[n_arrays:]]
    intp = context.get_value_type(types.intp)
    n = cgutils.unpack_tuple(builder, arrays[0].shape)[0]
    full = builder.sub(n, builder.srem(n, intp(BLOCK)))
    zero = ir.Constant(_VT, [0.0] * W)
    accs = [cgutils.alloca_once_value(builder, zero) for _ in range(BLOCK // W)]
    summed = []

    def ptr(base, i):
        return builder.bitcast(builder.gep(base, [i]), _VT.as_pointer())

    def block(i0, load, store):
        for q, acc in enumerate(accs):
            i = builder.add(i0, intp(q * W))
            vals = [load(ptr(d, i), i) if k in reads else None for k, d in enumerate(data)]
            stores, term = body(builder, vals, scalars)
            for k, v in stores.items():
                store(v, ptr(data[k], i), i)
            if term is not None:
                builder.store(builder.fadd(builder.load(acc), term), acc)
            summed.append(term is not None)

    with cgutils.for_range_slice(builder, intp(0), full, intp(BLOCK), intp) as (i0, _):
        block(i0, lambda p, i: builder.load(p, align=8), lambda v, p, i: builder.store(v, p, align=8))

    mload, mstore = _masked(builder, "load"), _masked(builder, "store")
    lane = ir.Constant(ir.VectorType(intp, W), list(range(W)))

    def mask(i):                                  # lanes i .. i + 7 that are below n
        idx = builder.add(_splat(builder, i), lane)
        return builder.icmp_signed("<", idx, _splat(builder, n))
    with builder.if_then(builder.icmp_signed("<", full, n)):
        block(full, lambda p, i: builder.call(mload, [p, _I32(8), mask(i), zero]),
              lambda v, p, i: builder.call(mstore, [v, p, _I32(8), mask(i)]))

    if not any(summed):
        return None
    a = [builder.load(acc) for acc in accs]
    t = builder.fadd(builder.fadd(a[0], a[1]), builder.fadd(a[2], a[3]))       # projection.combine's tree

    def half(v, lo, m):
        return builder.shuffle_vector(v, ir.Constant(v.type, ir.Undefined), ir.Constant(
            ir.VectorType(_I32, m), list(range(lo, lo + m))))
    u = builder.fadd(half(t, 0, 4), half(t, 4, 4))
    w = builder.fadd(half(u, 0, 2), half(u, 2, 2))
    return builder.fadd(builder.extract_element(w, _I32(0)), builder.extract_element(w, _I32(1)))


def _splat(builder, v):
    vt = ir.VectorType(v.type, W)
    out = ir.Constant(vt, ir.Undefined)
    for k in range(W):
        out = builder.insert_element(out, v, _I32(k))
    return out


def is_vec(a):
    return isinstance(a, types.Array) and a.dtype == types.float64 and a.ndim == 1 and a.layout == "C"


@intrinsic
def rk4_stage(typingctx, th, dth, kth, ths, c, first):
    """kth = dth if first else kth + 2 dth; ths = th + c dth; returns ||ths||^2 (lane order)."""
    if not (all(is_vec(a) for a in (th, dth, kth, ths)) and c == types.float64 and first == types.boolean):
        return None
    sig = types.float64(th, dth, kth, ths, types.float64, types.boolean)

    def codegen(context, builder, signature, args):
        def body(first_stage):
            def f(bld, v, s):                     # v: th, dth, kth, ths
                k = v[1] if first_stage else bld.fadd(v[2], bld.fmul(ir.Constant(_VT, [2.0] * W), v[1]))
                y = bld.fadd(v[0], bld.fmul(s[0], v[1]))
                return {2: k, 3: y}, bld.fmul(y, y)
            return f
        res = cgutils.alloca_once(builder, _F64)
        with builder.if_else(args[5]) as (then, otherwise):   # two loops, no test per weight
            with then:
                builder.store(_fused(context, builder, signature, args[:5], 4, (0, 1), body(True)), res)
            with otherwise:
                builder.store(_fused(context, builder, signature, args[:5], 4, (0, 1, 2), body(False)), res)
        return builder.load(res)
    return sig, codegen


@intrinsic
def rk4_final(typingctx, th, kth, dth, h6):
    """th = th + h6 (kth + dth); returns ||th||^2 (lane order)."""
    if not (all(is_vec(a) for a in (th, kth, dth)) and h6 == types.float64):
        return None
    sig = types.float64(th, kth, dth, types.float64)

    def body(bld, v, s):
        y = bld.fadd(v[0], bld.fmul(s[0], bld.fadd(v[1], v[2])))
        return {0: y}, bld.fmul(y, y)

    def codegen(context, builder, signature, args):
        return _fused(context, builder, signature, args, 3, (0, 1, 2), body)
    return sig, codegen


@intrinsic
def euler_step(typingctx, th, dth, dt):
    """th = th + dt dth; returns ||th||^2 (lane order)."""
    if not (all(is_vec(a) for a in (th, dth)) and dt == types.float64):
        return None
    sig = types.float64(th, dth, types.float64)

    def body(bld, v, s):
        y = bld.fadd(v[0], bld.fmul(s[0], v[1]))
        return {0: y}, bld.fmul(y, y)

    def codegen(context, builder, signature, args):
        return _fused(context, builder, signature, args, 2, (0, 1), body)
    return sig, codegen


@intrinsic
def dot(typingctx, a, b):
    """a^T b (lane order: the same bits as projection.dot)."""
    if not (is_vec(a) and is_vec(b)):
        return None
    sig = types.float64(a, b)

    def body(bld, v, s):
        return {}, bld.fmul(v[0], v[1])

    def codegen(context, builder, signature, args):
        return _fused(context, builder, signature, args, 2, (0, 1), body)
    return sig, codegen


@intrinsic
def remove(typingctx, dth, th, c):
    """dth = dth - th c: the projection's removal of the outward component."""
    if not (is_vec(dth) and is_vec(th) and c == types.float64):
        return None
    sig = types.void(dth, th, types.float64)

    def body(bld, v, s):
        return {0: bld.fsub(v[0], bld.fmul(v[1], s[0]))}, None

    def codegen(context, builder, signature, args):
        _fused(context, builder, signature, args, 2, (0, 1), body)
        return context.get_dummy_value()
    return sig, codegen


@intrinsic
def scale(typingctx, th, c):
    """th = c th; returns ||th||^2 (lane order)."""
    if not (is_vec(th) and c == types.float64):
        return None
    sig = types.float64(th, types.float64)

    def body(bld, v, s):
        y = bld.fmul(v[0], s[0])
        return {0: y}, bld.fmul(y, y)

    def codegen(context, builder, signature, args):
        return _fused(context, builder, signature, args, 1, (0,), body)
    return sig, codegen


@njit(cache=True, inline="always")
def empty(n):
    """An uninitialised float64 vector of length n whose data starts on a 64-byte boundary."""
    raw = np.empty(n + 8)
    off = (-raw.ctypes.data % 64) // 8
    return raw[off:off + n]
