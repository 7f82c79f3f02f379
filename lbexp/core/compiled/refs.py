"""Borrowed arrays for the batched loop: views that numba does not reference-count.

Why: numba counts references to an array by atomic increments and decrements (NRT_incref and
NRT_decref) on its memory's header, and the loop's inlined helpers (rhs.rhs_batch, fusion.*, the
scratch tuple) assign arrays across their call boundaries several hundred times a step. Sampling
the feedback-only batched run (benchmarks/bench.py roofline) found half its time in those two
functions. A borrowed view has the same data, shape and strides but no memory header, so each
count is a null test and a return. It owns nothing: the arrays it was made from must stay alive
while it is used, which is what `held` and `release` are for (batched._simulate holds every array
it borrows until after its last step).
"""

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def borrowed(typingctx, a):
    """a's data, shape and strides, with no memory header and no parent: never counted, never freed."""
    if not isinstance(a, types.Array):
        return None

    def codegen(context, builder, signature, args):
        src = context.make_array(a)(context, builder, args[0])
        dst = context.make_array(a)(context, builder)
        cgutils.copy_struct(dst, src)
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()
    return a(a), codegen


@intrinsic
def release(typingctx, held):
    """Nothing: a use of `held` (the tuple owning the borrowed arrays) after the last use of any of
    them, so that numba does not free them before it."""
    def codegen(context, builder, signature, args):
        return context.get_dummy_value()
    return types.none(held), codegen
