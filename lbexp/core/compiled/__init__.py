"""The compiled backend: the closed loop of closed_loop.py as one numba kernel (kernel.py) and
its seed-batched twin (batched.py, lanes.py), run from Python by host.py; the network pass
written out for one shape (codegen.py), lbexp's tanh and the passes over the weight vector as
LLVM vector IR (simd.py, weights.py), and the cache of what they compile (jitcache.py). Same
maths as the reference, the same operations in the same order (docs/architecture.md)."""
