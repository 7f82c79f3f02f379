"""Step-size study: one configuration over seeds at dt, dt/2, dt/4, compared as distributions.

Per-run metrics do not converge on the paper's plant (docs/paper.md, "Why one run proves little"); what should
settle as dt shrinks is the distribution over seeds: the median, the quartiles and the share of
runs that diverge. Runs go through the normal runner and store, so a study resumes too.
"""

import numpy as np

from ..config.sweep import expand
from ..errors import UserError
from ..execution import runner
from ..record.columns import shown_in
from ..status import Status
from ..store import Store

METRICS = shown_in("converge")


def study(overrides, seeds, store_dir, quiet=False, factors=(1, 2, 4), command="", yes=False):
    """`lbexp converge`: the configuration of `overrides` over `seeds` seeds at dt, dt/2, dt/4, and a
    table of each step size's metric distributions. `yes` allows runs beyond runner.max_steps."""
    if seeds < 1:
        raise UserError(f"must be >= 1, got {seeds}", "--seeds")
    base = expand(overrides)[0][0]
    dt0 = base.solver.dt
    dts = [dt0 / f for f in factors]
    cfgs = []
    for dt in dts:
        jobs = expand(list(overrides) + [f"solver.dt={dt!r}", f"seed=range(0,{seeds})", "study=convergence"])
        cfgs += [c for c, _ in jobs]
    st = Store(store_dir)
    tally = runner.sweep(cfgs, st, runner.Options.from_config(base, quiet=quiet, command=command, yes=yes))
    if tally.refused:
        raise UserError(tally.refused[0][1])
    import pandas as pd
    df = pd.DataFrame.from_dict(tally.results(st, columns=["status", "wall_s", *METRICS]), orient="index")
    lines = [f"step-size study: {' '.join(overrides) or '(defaults)'}, {seeds} seeds, solver.method={base.solver.method}",
             "| solver.dt | diverged | " + " | ".join(f"{m} median [IQR]" for m in METRICS) + " | wall_s median |",
             "|---" * (3 + len(METRICS)) + "|"]
    for dt in dts:
        ids = [rid for rid, c in zip(tally.run_ids, cfgs) if c.solver.dt == dt]
        sub = df.loc[[i for i in ids if i in df.index]]
        ok = sub[sub["status"] == Status.OK]
        cells = []
        for m in METRICS:
            q = np.nanpercentile(ok[m], [25, 50, 75]) if len(ok) else [np.nan] * 3
            cells.append(f"{q[1]:.3g} [{q[0]:.3g}, {q[2]:.3g}]")
        lines.append(f"| {dt:g} | {int((sub['status'] == Status.DIVERGED).sum())}/{len(sub)} | " + " | ".join(cells)
                     + f" | {np.nanmedian(sub['wall_s']) if len(sub) else np.nan:.3g} |")
    return "\n".join(lines)
