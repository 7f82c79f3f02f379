"""Calling a generated network pass, or a user plant's functions, by address from a compiled loop
(kernel.py, batched.py).

Why an address: a dispatcher passed to a cached function is baked in as a dynamic global, which
numba will not cache; an address passed at run time is an ordinary argument, so one cached loop
serves every network shape (jitcache.net_address, netb_address) and every user plant
(jitcache.plant_address).
"""

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from . import jitcache


@intrinsic
def call_net(typingctx, addr, th, dims, buf, masks, mi, delta0, out, dth, backward):
    """net_c at address `addr` on these arrays (C-contiguous, as the loop allocates them); the
    backward pass unless `backward` is 0.

    Why an address: a dispatcher passed to a cached function is baked in as a dynamic global,
    which numba will not cache; an address passed at run time is an ordinary argument, so one
    cached loop serves every network shape.
    """
    arrays = (th, dims, buf, masks, delta0, out, dth)
    if not isinstance(addr, types.Integer) or not all(isinstance(a, types.Array) and a.layout == "C" for a in arrays):
        return None                                      # net_c indexes its arguments as C arrays
    sig = types.void(types.intp, th, dims, buf, masks, types.intp, delta0, out, dth, types.intp)

    def codegen_(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [context.get_value_type(t) for t in jitcache.NET_C_SIG.args])
        vals = []
        for k, (ty, v) in enumerate(zip(signature.args[1:], args[1:])):
            if k in (4, 8):                              # mi, backward
                vals.append(v)
                continue
            ary = context.make_array(ty)(context, builder, v)
            vals.append(builder.bitcast(ary.data, fnty.args[len(vals)]))
            if k == 3:                                   # masks: its shape follows the pointer
                vals += cgutils.unpack_tuple(builder, ary.shape)
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), vals)
        return context.get_dummy_value()
    return sig, codegen_


@intrinsic
def call_netb(typingctx, addr, th, buf, masks, n_masks, mo, delta0, out, w0, kth, P, Q, sc, gn, backward):
    """netb_c at address `addr` (a generated batched pass) on these C-contiguous arrays; the
    backward pass, with the update it writes (lanes.bwd_layer), unless `backward` is 0."""
    arrays = (th, buf, masks, delta0, out, w0, kth, P, Q, sc, gn)
    if not isinstance(addr, types.Integer) or not all(isinstance(a, types.Array) and a.layout == "C" for a in arrays):
        return None
    sig = types.void(types.intp, th, buf, masks, types.intp, types.intp, delta0, out, w0, kth, P, Q, sc, gn, types.intp)

    def codegen_(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [context.get_value_type(t) for t in jitcache.NETB_C_SIG.args])
        vals = []
        for ty, v in zip(signature.args[1:], args[1:]):
            if isinstance(ty, types.Array):
                vals.append(builder.bitcast(context.make_array(ty)(context, builder, v).data, fnty.args[len(vals)]))
            else:
                vals.append(v)
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), vals)
        return context.get_dummy_value()
    return sig, codegen_


class PlantError(Exception):
    """A user plant's function raised inside the loop: args = (which, t, x), the call to replay
    (codegen.plant_entry: 0 f(x, out), 1 x_d(t, out), 2 its derivative)."""


@intrinsic
def _call_plant(typingctx, addr, which, t, x, out):
    """plant_c at address `addr` (codegen.plant_entry) on C-contiguous x and out: its status."""
    if not (isinstance(addr, types.Integer) and all(isinstance(a, types.Array) and a.layout == "C" for a in (x, out))):
        return None
    sig = types.int64(types.intp, types.intp, types.float64, x, out)

    def codegen_(context, builder, signature, args):
        c_args = jitcache.PLANT_C_SIG.args
        fnty = ir.FunctionType(context.get_value_type(jitcache.PLANT_C_SIG.return_type),
                               [context.get_value_type(t) for t in c_args])
        ptrs = [builder.bitcast(context.make_array(ty)(context, builder, v).data, fnty.args[2 + k])
                for k, (ty, v) in enumerate(zip(signature.args[3:], args[3:]))]
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]] + ptrs)
    return sig, codegen_


# The plant functions of the shared user loop (codegen.loop_source(user=True)): plant_code is
# the address of the plant's plant_c, and a raise inside it stops the loop with PlantError.
@njit(cache=True, inline="always")
def plant_f(addr, x, out):
    if _call_plant(addr, 0, 0.0, x, out) != 0:
        raise PlantError(0, 0.0, x.copy())


@njit(cache=True, inline="always")
def plant_xd(addr, t, out):
    if _call_plant(addr, 1, t, out, out) != 0:
        raise PlantError(1, t, out.copy())


@njit(cache=True, inline="always")
def plant_xd_dot(addr, t, out):
    if _call_plant(addr, 2, t, out, out) != 0:
        raise PlantError(2, t, out.copy())
