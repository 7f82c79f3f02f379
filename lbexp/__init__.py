"""lbexp: experiments with the Lyapunov-based (dropout) deep neural network controller."""

__version__ = "0.1.0"
# Bump when a change alters what a config computes: it enters every run_id and every summary row.
# 2: lbexp's own tanh (core/compiled/simd.py), inner products in 32 lanes (core/projection.py).
# 3: the discrete projection (core/projection.py to_ball): theta_hat scaled back onto the ball
#    after a step that left it; runs where theta_hat never leaves the ball are unchanged.
#    Amended within 3 (record/identity.py AMENDMENTS: the runs concerned hash the name, so they get
#    new run ids and stored ones are never served): feedback_offtraj, offtraj_rms and offtraj_max of
#    network.enabled=false runs (the feedback baseline) are ||f|| (Phi_hat = 0, what that controller
#    uses), no longer the error of the initial network it never evaluates.
# 4: no CPU-dependent arithmetic in anything a run stores (core/sums.py): ||theta_hat(0)|| (theta_bar,
#    theta0_norm) exactly rounded, not BLAS's dot; the off-trajectory error, the layer table and the
#    noise's x_d RMS in lbexp's order, not BLAS's or numpy's; the off-trajectory radii by libm's pow,
#    not numpy's SIMD power. Runs whose projection never acts keep version 3's trajectories.
NUMERICS_VERSION = 4

# The architecture: lbexp's packages, lowest first. A module may import its own package and those
# below it, never one above (tests/test_core_purity.py reads the tree against this; docs/architecture.md).
LAYERS = ("core",        # the numerics: the closed loop, the network, the compiled kernels; no I/O but the compile cache's
          "config",      # Hydra composition, the schema, validation, the cost of a run
          "record",      # what a run is and measured: its run id, provenance, the summary schema
          "store",       # the run store's files and tables, selection, SQL, migration
          "execution",   # one run from a config, jobs in workers, sweeps over executors
          "report",      # tables and figures from the store alone
          "studies",     # studies built of sweeps: tuning, the fair comparison, convergence
          )
# top-level modules: lbexp/__init__.py, errors.py and status.py below every package, the entry points above
BOTTOM = ("errors", "status")
TOP = ("cli", "api", "__main__")


def main():
    """The `lbexp` command.

    The CLI is imported here rather than by the console script itself: every worker of a sweep
    re-imports the script that started the parent (multiprocessing's rule for __main__), and
    would otherwise import the whole CLI, Hydra and Typer, for nothing.
    """
    from .cli import main as cli_main
    return cli_main()
