"""What many CLI tests share: a tiny run (0.05 s, dt 1e-3, masks every 0.01 s) and a CLI invoker."""

from typer.testing import CliRunner

from lbexp.cli import app

TINY = ["horizon=0.05", "dropout.period=0.01", "dropout.until=0.03", "gains.gamma_switch=[0.02]",
        "metrics.transient_end=0.02", "solver.dt=1e-3", "offtraj.points=10"]
RUNNER = CliRunner()


def invoke(*args):
    """The CLI called in-process with `args` (paths and numbers stringified)."""
    return RUNNER.invoke(app, [str(a) for a in args])


def edit(cfg, changes):
    """Another resolved config: `cfg` with the dotted keys of `changes` set, not validated (a
    test's way to make a config that validation would refuse): lbexp's own edit, check=False."""
    from lbexp.config.resolved import edit as edit_config
    return edit_config(cfg, changes, check=False)


def get(cfg, key):
    """The value at the dotted `key` of a resolved config."""
    for part in key.split("."):
        cfg = cfg[int(part)] if isinstance(cfg, tuple) else getattr(cfg, part)
    return cfg
