"""The compiled loops' scalars, each named once.

host.params packs a Problem's scalars into two arrays in the order of FPAR and IPAR, and
kernel.py and batched.py read them by the index constants made here from the same tuples:
F_<NAME> for fpar, I_<NAME> for ipar (F_KE = FPAR.index("ke"), ...). A slot added, moved or
removed here moves the packing and every reader with it; numba reads the constants at compile
time, and the compiled loops' cache keys on this file with the rest of lbexp.core.

Why packed: a call of more than 30 arguments compiles to CALL_FUNCTION_EX, which numba cannot
inline. The true plant's parameters (disturbance.uncertainty) follow FPAR, from PRM on.
"""

FPAR = ("ke", "ks", "theta_bar", "dt", "max_state", "sat_threshold", "alpha",
        # the disturbance (core/disturbance.py)
        "dist_kind", "dist_amp", "dist_start", "dist_freq", "u_max", "noisy", "uncertain",
        # projection.kind=sigma's leak
        "sigma")
IPAR = ("until_steps", "n_steps", "method", "record_every", "transient_steps", "net_on", "snap_every", "fixed", "fuse")
PRM = len(FPAR)

for _prefix, _names in (("F_", FPAR), ("I_", IPAR)):
    for _i, _name in enumerate(_names):
        globals()[_prefix + _name.upper()] = _i
del _prefix, _names, _i, _name
