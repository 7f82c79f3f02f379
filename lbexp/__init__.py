"""lbexp: experiments with the Lyapunov-based (dropout) deep neural network controller."""

__version__ = "0.1.0"
# Bump when a change alters what a config computes: it enters every run_id and every summary row.
# 2: lbexp's own tanh (core/compiled/simd.py), inner products in 32 lanes (core/projection.py).
# 3: the discrete projection (core/projection.py to_ball): theta_hat scaled back onto the ball
#    after a step that left it; runs where theta_hat never leaves the ball are unchanged.
NUMERICS_VERSION = 3


def main():
    """The `lbexp` command.

    The CLI is imported here rather than by the console script itself: every worker of a sweep
    re-imports the script that started the parent (multiprocessing's rule for __main__), and
    would otherwise import the whole CLI, Hydra and Typer, for nothing.
    """
    from .cli import main as cli_main
    return cli_main()
