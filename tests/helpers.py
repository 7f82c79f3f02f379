"""What many CLI tests share: a tiny run (0.05 s, dt 1e-3, masks every 0.01 s) and a CLI invoker."""

from typer.testing import CliRunner

from lbexp.cli import app

TINY = ["horizon=0.05", "dropout.period=0.01", "dropout.until=0.03", "gains.gamma_switch=[0.02]",
        "metrics.transient_end=0.02", "solver.dt=1e-3", "offtraj.points=10"]
RUNNER = CliRunner()


def invoke(*args):
    """The CLI called in-process with `args` (paths and numbers stringified)."""
    return RUNNER.invoke(app, [str(a) for a in args])
