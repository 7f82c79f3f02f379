"""lbexp's tanh, defined once as LLVM IR and emitted for one lane (tanh1) or a vector (tanh2/4/8,
act_block).

Why its own tanh: libm's is an opaque call (70 of them per right-hand side of the paper
network, once most of an evaluation) that the compiler can neither vectorise nor overlap well, and
LLVM will not vectorise a scalar formula across a layer's columns by itself (too deep for its
straight-line vectoriser, too short a loop for its loop vectoriser). Why IR: the scalar
version (activations.tanh, used by the reference) and the vector versions (the generated
kernel) come from the same builder function below, operation for operation, so each lane
equals the scalar result bit for bit by construction; tests/test_network.py checks it, and
measures the accuracy against long double (at most 2 ulp).

The formula, for a = min(|x|, 19.1) (tanh(19.1) rounds to 1):
    tanh(a) = expm1(2a) / (expm1(2a) + 2),
    2a = k ln2 + r with |r| <= ln2 / 2 (Cody-Waite split of ln2, as in fdlibm),
    expm1(2a) = 2^k expm1(r) + (2^k - 1),  expm1(r) = r + r^2 q(r),
with q the Taylor series of (e^r - 1 - r) / r^2 to r^12 / 14! (truncation below 2e-17
relative) evaluated by Estrin's scheme with fused multiply-adds, k found by the round-to-
nearest shifter constant 1.5 * 2^52 and 2^k built in the exponent bits. Each layer's tanh
sits on the critical path of the forward pass, so the scheme is chosen for latency: about 70
cycles where Horner's rule and a floor() took about 140.

fma is IEEE's fused multiply-add (one rounding), the same result on every machine; CPUs
without it (x86 before Haswell) compute it in software, correctly but slowly.
"""

import math

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

LANES = 8
LN2_HI = 6.93147180369123816490e-01    # k * LN2_HI is exact for |k| < 2^11 (fdlibm)
LN2_LO = 1.90821492927058770002e-10
INV_LN2_X2 = 2.0 * 1.44269504088896338700e+00   # 2a / ln2 in one product
SHIFTER = 6755399441055744.0           # 1.5 * 2^52: adding it rounds to an integer in the low bits
CLAMP = 19.1
C = [1.0 / math.factorial(i + 2) for i in range(13)]

_F64 = ir.DoubleType()
_I64 = ir.IntType(64)


def _suffix(ty):
    return f"v{ty.count}f64" if isinstance(ty, ir.VectorType) else "f64"


def _const(ty, v):
    if isinstance(ty, ir.VectorType):
        return ir.Constant(ty, [v] * ty.count)
    return ir.Constant(ty, v)


def tanh_ir(builder, x):
    """IR computing tanh(x) for x of type double or <N x double>."""
    ty = x.type
    ity = ir.VectorType(_I64, ty.count) if isinstance(ty, ir.VectorType) else _I64
    mod = builder.module

    def intr(name, nargs):
        return cgutils.get_or_insert_function(mod, ir.FunctionType(ty, [ty] * nargs), f"llvm.{name}.{_suffix(ty)}")
    fabs, copysign, fma_ = intr("fabs", 1), intr("copysign", 2), intr("fma", 3)

    def k(v):
        return _const(ty, v)

    def fma(a, b, c):                                 # a * b + c, one rounding
        return builder.call(fma_, [a, b, c])
    add, sub, mul = builder.fadd, builder.fsub, builder.fmul
    a = builder.call(fabs, [x])
    a = builder.select(builder.fcmp_ordered("<=", a, k(CLAMP)), a, k(CLAMP))   # NaN -> CLAMP: keeps k defined
    y = add(a, a)
    kf = fma(a, k(INV_LN2_X2), k(SHIFTER))            # SHIFTER + round(2a / ln2)
    kd = sub(kf, k(SHIFTER))                          # exact: k as a double
    r = fma(kd, k(-LN2_LO), fma(kd, k(-LN2_HI), y))
    r2 = mul(r, r)
    r4 = mul(r2, r2)
    r8 = mul(r4, r4)

    def pair(i):                                      # C_i + C_{i+1} r
        return fma(k(C[i + 1]), r, k(C[i]))
    q0 = fma(pair(2), r2, pair(0))
    q1 = fma(pair(6), r2, pair(4))
    q2 = fma(pair(10), r2, pair(8))
    w0 = fma(q1, r4, q0)
    w1 = fma(k(C[12]), r4, q2)
    q = fma(w1, r8, w0)
    # 2^k: k (0..55) sits in the low mantissa bits of kf; shift it into the exponent of 1.0
    kbits = builder.sub(builder.bitcast(kf, ity), builder.bitcast(k(SHIFTER), ity))
    s = builder.bitcast(builder.add(builder.shl(kbits, _const(ity, 52)), builder.bitcast(k(1.0), ity)), ty)
    em1 = fma(s, fma(r2, q, r), sub(s, k(1.0)))
    t = builder.call(copysign, [builder.fdiv(em1, add(em1, k(2.0))), x])
    return builder.select(builder.fcmp_ordered("==", x, x), t, x)   # NaN in, NaN out


@intrinsic
def tanh1(typingctx, x):
    """tanh of one float64."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return tanh_ir(builder, args[0])
    return types.float64(types.float64), codegen


def lanes_for(w):
    """The narrowest vector (2, 4 or 8 lanes) for a block of w <= 8 columns: a division of
    eight lanes is slower than one of two, and a layer's last block is often short."""
    return next(n for n in (2, 4, 8) if n >= w)


def _is_f64_array(a, ndim):
    return isinstance(a, types.Array) and a.dtype == types.float64 and a.ndim == ndim


def _pointer(context, builder, arrty, val, idx):
    """Address of val[idx] (no bounds check)."""
    ary = context.make_array(arrty)(context, builder, val)
    return cgutils.get_item_pointer2(context, builder, ary.data, cgutils.unpack_tuple(builder, ary.shape),
                                     cgutils.unpack_tuple(builder, ary.strides), arrty.layout, idx,
                                     wraparound=False, boundscheck=False)


def _vector(builder, scalars):
    v = ir.Constant(ir.VectorType(_F64, len(scalars)), ir.Undefined)
    for lane, x in enumerate(scalars):
        v = builder.insert_element(v, x, _I64(lane))
    return v


def _tanh_store(lanes):
    """Codegen for dst[j:j+lanes] = tanh of `lanes` scalars (one vector store; no bounds check)."""
    def codegen(context, builder, signature, args):
        v = _vector(builder, args[2:2 + lanes])
        ptr = _pointer(context, builder, signature.args[0], args[0], [args[1]])
        builder.store(tanh_ir(builder, v), builder.bitcast(ptr, v.type.as_pointer()), align=8)
        return context.get_dummy_value()
    return codegen


def _tanh_sig(dst, lanes):
    if not _is_f64_array(dst, 1):
        return None
    return types.void(dst, types.intp, *([types.float64] * lanes)), _tanh_store(lanes)


@intrinsic
def tanh8(typingctx, dst, j, z0, z1, z2, z3, z4, z5, z6, z7):
    """dst[j:j+8] = tanh of the eight scalars z0..z7 (one vector; no bounds check)."""
    return _tanh_sig(dst, 8)


@intrinsic
def tanh4(typingctx, dst, j, z0, z1, z2, z3):
    """dst[j:j+4] = tanh of z0..z3."""
    return _tanh_sig(dst, 4)


@intrinsic
def tanh2(typingctx, dst, j, z0, z1):
    """dst[j:j+2] = tanh of z0, z1."""
    return _tanh_sig(dst, 2)


# Activations whose phi and phi' follow from t = tanh(scaled z) alone (activations.act / dact,
# operation for operation): 0 tanh (phi = t, phi' = 1 - t^2), 1 sigmoid (phi = 0.5 (1 + t),
# phi' = phi (1 - phi)).
VECTOR_CODES = (0, 1)


def phi_dphi(builder, code, t):
    one = _const(t.type, 1.0)
    if code == 0:
        return t, builder.fsub(one, builder.fmul(t, t))
    a = builder.fmul(_const(t.type, 0.5), builder.fadd(one, t))
    return a, builder.fmul(a, builder.fsub(one, a))


@intrinsic(prefer_literal=True)
def act_block(typingctx, buf, aout, dout, masks, mi, j, c0, code, w, z0, z1, z2, z3, z4, z5, z6, z7):
    """One block of a hidden layer, in registers: t = tanh(z), then
    buf[aout + c0 + k] = R[k] phi and buf[dout + c0 + k] = R[k] phi' for k < w, R = masks[mi, j, c0:].

    z0..z7 are the block's scaled pre-activations (those past w are ignored); code (in
    VECTOR_CODES) and w (1..8) must be constants. Why: written from scalars, t went through
    memory (a vector store, then w scalar loads) and phi, phi' and the mask were applied lane by
    lane, a fifth of the network pass's instructions and a store-to-load wait on every layer's
    critical path. No bounds check.
    """
    if not (isinstance(code, types.IntegerLiteral) and code.literal_value in VECTOR_CODES
            and isinstance(w, types.IntegerLiteral) and 1 <= w.literal_value <= LANES
            and _is_f64_array(buf, 1) and _is_f64_array(masks, 3)):
        return None
    cv, wv = code.literal_value, w.literal_value
    lanes = lanes_for(wv)
    sig = types.void(buf, types.intp, types.intp, masks, types.intp, types.intp, types.intp, code, w,
                     *([types.float64] * LANES))

    def codegen(context, builder, signature, args):
        v = _vector(builder, args[9:9 + lanes])
        vt = v.type
        phi, dphi = phi_dphi(builder, cv, tanh_ir(builder, v))
        mp = _pointer(context, builder, signature.args[3], args[3], [args[4], args[5], args[6]])
        if wv == lanes:
            m = builder.load(builder.bitcast(mp, vt.as_pointer()), align=8)
        else:   # lanes past w may lie past the end of masks: load only the w that exist
            m = ir.Constant(vt, [0.0] * lanes)
            for lane in range(wv):
                m = builder.insert_element(m, builder.load(builder.gep(mp, [_I64(lane)])), _I64(lane))
        c0 = args[6]
        for off, val in ((args[1], builder.fmul(m, phi)), (args[2], builder.fmul(m, dphi))):
            p = _pointer(context, builder, signature.args[0], args[0], [builder.add(off, c0)])
            if wv == lanes:
                builder.store(val, builder.bitcast(p, vt.as_pointer()), align=8)
            else:
                for lane in range(wv):
                    builder.store(builder.extract_element(val, _I64(lane)), builder.gep(p, [_I64(lane)]))
        return context.get_dummy_value()
    return sig, codegen
