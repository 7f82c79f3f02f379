"""lbexp: experiments with the Lyapunov-based (dropout) deep neural network controller."""

__version__ = "0.1.0"
# Bump when a change alters what a config computes: it enters every run_id and every summary row.
# 2: lbexp's own tanh (core/simd.py), inner products in 32 lanes (core/projection.py).
NUMERICS_VERSION = 2
