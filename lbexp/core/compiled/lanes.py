"""The batched kernel's vector operations: B seeds of one configuration, one seed per lane.

Every array of a batch is stored lanes last: element i of seed l sits at i * B + l, so the B
seeds' copies of one weight, one neuron's value or one delta are one <B x double> vector, and
each operation of the single-seed pass becomes one full-width vector operation. Written as
LLVM IR because numba's loops over lanes do not become vector code (a lockstep pass in plain
numba was 2.9x slower a seed than the single-seed pass: benchmarks/results/2026-12-16.md).

Same bits per lane as the single-seed kernel, by construction:
- fwd_layer / bwd_layer are codegen's forward block and backward layer, operation for operation
  (z starts at 0.0 and adds th * v over the rows in order; phi and phi' from simd.tanh_ir and
  simd.phi_dphi, then times the mask; dth = v d, acc starts at 0.0 and adds th d over the
  columns in order, delta = phi' acc);
- the weight passes are weights.py's, with the 32 lanes of each seed's sum held as 32 vectors
  (one per lane of projection.dot, all seeds at once) and reduced by projection.combine's tree.
tests/test_batch.py checks whole runs lane by lane against the single-seed kernel with
numpy.array_equal.

All integer arguments but the mask offset are compile-time constants (literals in the
generated source): each layer's IR is specialised to its shape. No bounds checks.
"""

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .simd import VECTOR_CODES, phi_dphi, tanh_ir
from .weights import is_vec

_F64 = ir.DoubleType()
_I64 = ir.IntType(64)
_I32 = ir.IntType(32)
COLUMNS = 12          # forward accumulators kept in registers at once (16 vector registers)
SUM_LANES = 32        # projection.LANES
GROUP = 8             # sum lanes a weight pass accumulates at once


def _vt(B):
    return ir.VectorType(_F64, B)


def _const(B, v):
    return ir.Constant(_vt(B), [v] * B)


def _lit(*xs):
    return all(isinstance(x, types.IntegerLiteral) for x in xs)


def _data(context, builder, ty, val):
    return context.make_array(ty)(context, builder, val).data


class _Rows:
    """Row r of a lanes-last array (a <B x double> at element r * B)."""

    def __init__(self, builder, data, B):
        self.b, self.data, self.B = builder, data, B

    def ptr(self, r):
        r = r if isinstance(r, ir.Value) else _I64(r)
        off = self.b.mul(r, _I64(self.B))
        return self.b.bitcast(self.b.gep(self.data, [off]), _vt(self.B).as_pointer())

    def load(self, r):
        return self.b.load(self.ptr(r), align=8)

    def store(self, v, r):
        self.b.store(v, self.ptr(r), align=8)


def _add(builder, r, k):
    return builder.add(r, _I64(k)) if k else r


@intrinsic(prefer_literal=True)
def fwd_layer(typingctx, th, buf, masks, mo, out, base, La, Lb, ain, aout, dout, mrow, code, kind, B):
    """Forward pass of one layer for B seeds: z_c = sum over rows a (in order) of th[base + a Lb + c] v_a,
    v_a = buf row ain + a. Then by kind:
      0: a hidden layer of an activation in simd.VECTOR_CODES: buf row aout + c = m phi(z_c), row
         dout + c = m phi'(z_c), m = masks row mo / B + mrow + c (mo: the mask's element offset);
      1: another hidden activation: buf row aout + c = z_c, row dout + c = tanh of its scaled
         z_c (codegen finishes phi and phi' lane by lane, as the single-seed pass does);
      2: the output layer: out row c = z_c.
    """
    if not (is_vec(th) and is_vec(buf) and is_vec(masks) and is_vec(out) and isinstance(mo, types.Integer)
            and _lit(base, La, Lb, ain, aout, dout, mrow, code, kind, B)):
        return None
    sig = types.void(th, buf, masks, types.intp, out, base, La, Lb, ain, aout, dout, mrow, code, kind, B)
    base_, La_, Lb_, ain_, aout_, dout_, mrow_, code_, kind_, B_ = (
        x.literal_value for x in (base, La, Lb, ain, aout, dout, mrow, code, kind, B))

    def codegen(context, builder, signature, args):
        T, U, M, Out = (_Rows(builder, _data(context, builder, signature.args[i], args[i]), B_) for i in (0, 1, 2, 4))
        mrow0 = builder.add(builder.sdiv(args[3], _I64(B_)), _I64(mrow_))
        zero = _const(B_, 0.0)
        for c0 in range(0, Lb_, COLUMNS):
            w = min(COLUMNS, Lb_ - c0)
            accs = [cgutils.alloca_once_value(builder, zero) for _ in range(w)]
            with cgutils.for_range(builder, _I64(La_)) as loop:
                a = loop.index
                v = U.load(builder.add(a, _I64(ain_)))
                r = builder.add(builder.mul(a, _I64(Lb_)), _I64(base_ + c0))
                for k in range(w):
                    z = builder.load(accs[k])
                    builder.store(builder.fadd(z, builder.fmul(T.load(_add(builder, r, k)), v)), accs[k])
            for k in range(w):       # z parked in its phi slot (the output row, for the output layer)
                (Out.store(builder.load(accs[k]), c0 + k) if kind_ == 2 else
                 U.store(builder.load(accs[k]), aout_ + c0 + k))
        if kind_ == 2:
            return context.get_dummy_value()
        # the activation in one rolled loop over the layer's columns: a copy of the tanh's operations
        # for each of 12 columns in flight spilled registers (and made the pass's code 12 times longer)
        with cgutils.for_range(builder, _I64(Lb_)) as loop:
            c = loop.index
            z = U.load(builder.add(c, _I64(aout_)))
            scaled = z if code_ == 0 else builder.fmul(_const(B_, 0.5), z)   # codegen.ACT's scaled z
            t = tanh_ir(builder, scaled)
            if kind_ == 1:
                U.store(t, builder.add(c, _I64(dout_)))       # z stays where it is
            else:
                phi, dphi = phi_dphi(builder, code_, t)
                m = M.load(builder.add(mrow0, c))
                U.store(builder.fmul(m, phi), builder.add(c, _I64(aout_)))
                U.store(builder.fmul(m, dphi), builder.add(c, _I64(dout_)))
        return context.get_dummy_value()
    if kind_ == 0 and code_ not in VECTOR_CODES:
        return None
    return sig, codegen


@intrinsic(prefer_literal=True)
def bwd_layer(typingctx, th, buf, dcur, dnext, w0, kth, P, Q, sc, gn, base, La, Lb, ain, dphi, cur, nxt, gfirst, B):
    """Backward pass of one layer for B seeds, with the weights' RK4 or Euler arithmetic fused in.

    With d_b = row cur + b of dcur and v_a = buf row ain + a, each weight's g = v_a d_b (its entry
    of dth = Phi'^T delta0); if nxt >= 0, dnext row nxt + a = (buf row dphi + a) acc_a, acc_a = sum
    over b (in order, from 0.0) of th row base + a Lb + b times d_b. Then, for i = base + a Lb + b,
    with c, first, final = sc[0], sc[1] != 0, sc[2] != 0 (fusion.fuse_mode):
        P[i] = w0[i] + c (final ? kth[i] + g : g),    Q[i] = first ? g : kth[i] + 2 g,
    which is rk4_stage's update for the next stage (P = ths, Q = kth), rk4_final's (P = theta,
    final, Q a scratch), Euler's (P = theta, c = dt, first), or dth alone (Q = dth, first, P a
    scratch), operation for operation. A scratch is not written: Q at the final stage, P where c = 0
    (so `final` with `first` is not a case). gn row 0 = (gfirst ? 0 : gn) + ||v||^2 ||d||^2, this layer's
    share of ||dth||^2 (exact for an outer product; the loops bound theta_hat's norm with it).
    Each weight is read before it is written, so P may be th itself."""
    arrays = (th, buf, dcur, dnext, w0, kth, P, Q, sc, gn)
    if not (all(is_vec(x) for x in arrays) and _lit(base, La, Lb, ain, dphi, cur, nxt, gfirst, B)):
        return None
    sig = types.void(*arrays, base, La, Lb, ain, dphi, cur, nxt, gfirst, B)
    base_, La_, Lb_, ain_, dphi_, cur_, nxt_, gfirst_, B_ = (
        x.literal_value for x in (base, La, Lb, ain, dphi, cur, nxt, gfirst, B))

    def codegen(context, builder, signature, args):
        T, U, D, N, W, K, Pr, Qr, _, G = (_Rows(builder, _data(context, builder, signature.args[i], args[i]), B_)
                                          for i in range(10))
        scal = _data(context, builder, signature.args[8], args[8])
        c0, first0, final0 = (builder.load(builder.gep(scal, [_I64(k)])) for k in range(3))
        c = _splat(builder, c0, B_)
        zero, two = _const(B_, 0.0), _const(B_, 2.0)
        small = Lb_ <= COLUMNS
        ds = [D.load(cur_ + b) for b in range(Lb_)] if small else None
        sd = zero
        for b in range(Lb_):
            d = ds[b] if small else D.load(cur_ + b)
            sd = builder.fadd(sd, builder.fmul(d, d))
        sa = cgutils.alloca_once_value(builder, zero)

        def rows(kind):
            """The loop over the layer's rows for one kind of stage, each storing only what its stage
            uses: `first` P = w0 + c g, Q = g (kth not read); `dth` Q = g alone (c = 0: P would be a
            scratch); `middle` P = w0 + c g, Q = kth + 2 g; `final` P = w0 + c (kth + g) (Q would be
            a scratch). The select the generic body made per weight picked these same expressions."""
            with cgutils.for_range(builder, _I64(La_)) as loop:
                a = loop.index
                v = U.load(builder.add(a, _I64(ain_)))
                builder.store(builder.fadd(builder.load(sa), builder.fmul(v, v)), sa)
                r = builder.add(builder.mul(a, _I64(Lb_)), _I64(base_))
                acc = zero
                for b in range(Lb_):
                    d = ds[b] if small else D.load(cur_ + b)
                    i = _add(builder, r, b)
                    g = builder.fmul(v, d)
                    if nxt_ >= 0:
                        acc = builder.fadd(acc, builder.fmul(T.load(i), d))
                    if kind == "dth":
                        Qr.store(g, i)
                        continue
                    k = K.load(i) if kind in ("middle", "final") else None
                    w = builder.fadd(k, g) if kind == "final" else g
                    Pr.store(builder.fadd(W.load(i), builder.fmul(c, w)), i)
                    if kind == "first":
                        Qr.store(g, i)
                    elif kind == "middle":
                        Qr.store(builder.fadd(k, builder.fmul(two, g)), i)
                if nxt_ >= 0:
                    N.store(builder.fmul(U.load(builder.add(a, _I64(dphi_))), acc), builder.add(a, _I64(nxt_)))

        # one branch a layer on the stage's kind, taken the same way by every weight: the per-weight
        # selects (a masked add and a masked move each) and the kth loads of stage 0 are gone
        with builder.if_else(builder.fcmp_ordered("!=", final0, _F64(0.0))) as (final, other):
            with final:
                rows("final")
            with other:
                with builder.if_else(builder.fcmp_ordered("!=", first0, _F64(0.0))) as (first, middle):
                    with first:
                        with builder.if_else(builder.fcmp_ordered("==", c0, _F64(0.0))) as (only, update):
                            with only:
                                rows("dth")
                            with update:
                                rows("first")
                    with middle:
                        rows("middle")
        share = builder.fmul(builder.load(sa), sd)
        G.store(share if gfirst_ else builder.fadd(G.load(0), share), 0)
        return context.get_dummy_value()
    return sig, codegen


# --- passes over the B weight vectors (weights.py's, lane by lane) ---------------------------

def _splat(builder, v, B):
    out = ir.Constant(_vt(B), ir.Undefined)
    for k in range(B):
        out = builder.insert_element(out, v, _I64(k))
    return out


def _wpass(context, builder, sig, args, n_arrays, reads, body, B, sums=None, lane_scalars=(), select=None):
    """For each weight i (the B seeds' copies: one vector), load the arrays numbered in `reads`,
    body(builder, vectors, scalars) -> ({array number: vector to store}, term to sum or None).
    Terms go to sum lane i mod 32 and are reduced per seed by projection.combine's tree into
    the length-B array `sums`. `lane_scalars` are indices of B-long arrays among args, loaded
    as vectors (per-seed coefficients); `select`, the index of a B-long array: only seeds where
    it is nonzero take the stores (the others keep their values; their sums are not meaningful)."""
    intp = context.get_value_type(types.intp)
    rows = [_Rows(builder, _data(context, builder, sig.args[k], args[k]), B) for k in range(n_arrays)]
    n_el = cgutils.unpack_tuple(builder, context.make_array(sig.args[0])(context, builder, args[0]).shape)[0]
    n = builder.sdiv(n_el, intp(B))
    def lane_vector(k):
        return _Rows(builder, _data(context, builder, sig.args[k], args[k]), B).load(0)
    scal = [lane_vector(k) if k in lane_scalars else _splat(builder, args[k], B)
            for k in range(n_arrays, len(args)) if k not in (sums, select)]
    keep = None
    if select is not None:
        keep = builder.fcmp_ordered("!=", lane_vector(select), _const(B, 0.0))
    zero = _const(B, 0.0)
    accs = [cgutils.alloca_once_value(builder, zero) for _ in range(SUM_LANES)]
    summed = [False]

    def weight(i, acc):
        vals = [rows[k].load(i) if k in reads else None for k in range(n_arrays)]
        stores, term = body(builder, vals, scal)
        for k, v in stores.items():
            if keep is not None:
                v = builder.select(keep, v, vals[k] if vals[k] is not None else rows[k].load(i))
            rows[k].store(v, i)
        if term is not None:
            builder.store(builder.fadd(builder.load(acc), term), acc)
            summed[0] = True

    # A pass for each GROUP of sum lanes, over the weights that go to them: 32 lanes x B seeds of
    # accumulators would not fit the 16 vector registers, and the spills cost more than the pass.
    # Each weight is still visited once, and each lane's terms still arrive in increasing i.
    full = builder.sub(n, builder.srem(n, intp(SUM_LANES)))
    for g in range(0, SUM_LANES, GROUP):
        with cgutils.for_range_slice(builder, intp(0), full, intp(SUM_LANES), intp) as (i0, _):
            for q in range(g, g + GROUP):
                weight(builder.add(i0, intp(q)), accs[q])
    # the last, partial block: weight full + q goes to lane q. One rolled loop over an array of the
    # accumulators (indexed at run time) instead of 32 guarded copies of the body: a fifth of the
    # batched loop's IR, and seconds of its compilation
    table = cgutils.alloca_once(builder, ir.ArrayType(_vt(B), SUM_LANES))
    for q in range(SUM_LANES):
        builder.store(builder.load(accs[q]), builder.gep(table, [_I32(0), _I32(q)]))
    with cgutils.for_range_slice(builder, full, n, intp(1), intp) as (i, _):
        weight(i, builder.gep(table, [_I32(0), builder.trunc(builder.sub(i, full), ir.IntType(32))]))
    for q in range(SUM_LANES):
        builder.store(builder.load(builder.gep(table, [_I32(0), _I32(q)])), accs[q])
    if sums is None or not summed[0]:
        return
    s = [builder.load(a) for a in accs]
    t = [builder.fadd(builder.fadd(s[k], s[8 + k]), builder.fadd(s[16 + k], s[24 + k])) for k in range(8)]
    u = [builder.fadd(t[k], t[4 + k]) for k in range(4)]
    w = [builder.fadd(u[k], u[2 + k]) for k in range(2)]
    _Rows(builder, _data(context, builder, sig.args[sums], args[sums]), B).store(builder.fadd(w[0], w[1]), 0)


@intrinsic(prefer_literal=True)
def rk4_stage(typingctx, th, dth, kth, ths, sums, c, first, B):
    """Per seed: kth = dth if first else kth + 2 dth; ths = th + c dth; sums = ||ths||^2."""
    if not (all(is_vec(a) for a in (th, dth, kth, ths, sums)) and c == types.float64 and first == types.boolean
            and _lit(B)):
        return None
    B_ = B.literal_value
    sig = types.void(th, dth, kth, ths, sums, types.float64, types.boolean, B)

    def codegen(context, builder, signature, args):
        def body(first_stage):
            def f(bld, v, s):                     # v: th, dth, kth, ths, sums; s: c
                k = v[1] if first_stage else bld.fadd(v[2], bld.fmul(_const(B_, 2.0), v[1]))
                y = bld.fadd(v[0], bld.fmul(s[0], v[1]))
                return {2: k, 3: y}, bld.fmul(y, y)
            return f
        with builder.if_else(args[6]) as (then, otherwise):
            with then:
                _wpass(context, builder, signature, args[:6], 4, (0, 1), body(True), B_, sums=4)
            with otherwise:
                _wpass(context, builder, signature, args[:6], 4, (0, 1, 2), body(False), B_, sums=4)
        return context.get_dummy_value()
    return sig, codegen


def _typed(arrays, floats, lane_vectors, B):
    return (all(is_vec(a) for a in arrays + lane_vectors) and all(f == types.float64 for f in floats) and _lit(B))


@intrinsic(prefer_literal=True)
def rk4_final(typingctx, th, kth, dth, sums, h6, B):
    """Per seed: th = th + h6 (kth + dth); sums = ||th||^2."""
    if not _typed((th, kth, dth, sums), (h6,), (), B):
        return None
    B_ = B.literal_value

    def body(bld, v, s):
        y = bld.fadd(v[0], bld.fmul(s[0], bld.fadd(v[1], v[2])))
        return {0: y}, bld.fmul(y, y)

    def codegen(context, builder, signature, args):
        _wpass(context, builder, signature, args[:5], 3, (0, 1, 2), body, B_, sums=3)
        return context.get_dummy_value()
    return types.void(th, kth, dth, sums, types.float64, B), codegen


@intrinsic(prefer_literal=True)
def euler_step(typingctx, th, dth, sums, dt, B):
    """Per seed: th = th + dt dth; sums = ||th||^2."""
    if not _typed((th, dth, sums), (dt,), (), B):
        return None
    B_ = B.literal_value

    def body(bld, v, s):
        y = bld.fadd(v[0], bld.fmul(s[0], v[1]))
        return {0: y}, bld.fmul(y, y)

    def codegen(context, builder, signature, args):
        _wpass(context, builder, signature, args[:4], 2, (0, 1), body, B_, sums=2)
        return context.get_dummy_value()
    return types.void(th, dth, sums, types.float64, B), codegen


@intrinsic(prefer_literal=True)
def dot(typingctx, a, b, sums, B):
    """Per seed: sums = a^T b (projection.dot's order)."""
    if not _typed((a, b, sums), (), (), B):
        return None
    B_ = B.literal_value

    def body(bld, v, s):
        return {}, bld.fmul(v[0], v[1])

    def codegen(context, builder, signature, args):
        _wpass(context, builder, signature, args[:3], 2, (0, 1), body, B_, sums=2)
        return context.get_dummy_value()
    return types.void(a, b, sums, B), codegen


@intrinsic(prefer_literal=True)
def remove(typingctx, dth, th, c, keep, B):
    """Per seed with keep != 0: dth = dth - th c (c and keep: one value a seed)."""
    if not _typed((dth, th), (), (c, keep), B):
        return None
    B_ = B.literal_value

    def body(bld, v, s):
        return {0: bld.fsub(v[0], bld.fmul(v[1], s[0]))}, None

    def codegen(context, builder, signature, args):
        _wpass(context, builder, signature, args[:4], 2, (0, 1), body, B_, lane_scalars=(2,), select=3)
        return context.get_dummy_value()
    return types.void(dth, th, c, keep, B), codegen


@intrinsic(prefer_literal=True)
def scale(typingctx, th, sums, c, keep, B):
    """Per seed with keep != 0: th = c th and sums = ||th||^2 (sums of the other seeds: not set)."""
    if not _typed((th, sums), (), (c, keep), B):
        return None
    B_ = B.literal_value

    def body(bld, v, s):
        y = bld.fmul(v[0], s[0])
        return {0: y}, bld.fmul(y, y)

    def codegen(context, builder, signature, args):
        _wpass(context, builder, signature, args[:4], 1, (0,), body, B_, sums=1, lane_scalars=(2,), select=3)
        return context.get_dummy_value()
    return types.void(th, sums, c, keep, B), codegen


@intrinsic(prefer_literal=True)
def flat_counts(typingctx, masks, mrow, buf, brow, rows, thr, kept, flat, B):
    """Per seed, over `rows` neurons r: kept = the number whose mask (masks row mrow + r) is nonzero,
    flat = the number of those whose slope (buf row brow + r) is below thr in magnitude. Counts held
    in doubles, exact (kernel._simulate's integer counts, as its flat / kept reads them)."""
    if not (_typed((masks, buf, kept, flat), (thr,), (), B) and all(isinstance(x, types.Integer) for x in (mrow, brow, rows))):
        return None
    B_ = B.literal_value
    sig = types.void(masks, types.intp, buf, types.intp, types.intp, types.float64, kept, flat, B)

    def codegen(context, builder, signature, args):
        M, U, K, F = (_Rows(builder, _data(context, builder, signature.args[i], args[i]), B_) for i in (0, 2, 6, 7))
        zero, one = _const(B_, 0.0), _const(B_, 1.0)
        limit = _splat(builder, args[5], B_)
        below = builder.fsub(zero, limit)       # |v| < limit as -limit < v < limit: the same decision, NaN false
        nk, nf = cgutils.alloca_once_value(builder, zero), cgutils.alloca_once_value(builder, zero)
        with cgutils.for_range(builder, args[4]) as loop:
            r = loop.index
            on = builder.fcmp_unordered("!=", M.load(builder.add(args[1], r)), zero)
            v = U.load(builder.add(args[3], r))
            low = builder.and_(builder.fcmp_ordered("<", v, limit), builder.fcmp_ordered(">", v, below))
            builder.store(builder.fadd(builder.load(nk), builder.select(on, one, zero)), nk)
            builder.store(builder.fadd(builder.load(nf), builder.select(builder.and_(on, low), one, zero)), nf)
        K.store(builder.load(nk), 0)
        F.store(builder.load(nf), 0)
        return context.get_dummy_value()
    return sig, codegen
