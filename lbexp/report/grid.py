"""`lbexp report grid`: one metric against one or two swept config keys, from the store alone.

Per cell (a value of --x, and of --y if given): finished runs, diverged runs with the failure
rate's Wilson 95 % interval, the median over every seed (a diverged run counts as worse than every
finished one: report/outcomes.py) and a bootstrap 95 % interval of it, and, labelled, the median
over the finished runs alone. Cells with no run stay empty (NaN in the CSV, a gap in a line, a
marked square in a heatmap); a cell whose median is a divergence (at least half its seeds diverged) is
inf in the CSV and a triangle at the top of a line plot; nothing is interpolated.
"""

import numpy as np

from ..errors import UserError
from ..record.columns import METRICS, canonical, config_columns
from . import file_stem, output_dir, stale_note
from .figures import error_bars
from .outcomes import DIVERGED, runs, scores
from .stats import median_ci, wilson

KEYS = ["variant"] + [k for k, _ in config_columns()]     # the study's variant label, then the physics


def _check(df, study, x, y, metric):
    if metric not in METRICS:
        raise UserError(f"unknown metric {metric!r} (allowed: {', '.join(METRICS)})", "--metric")
    for opt, key in (("--x", x), ("--y", y)):
        if key is not None and key not in KEYS:
            raise UserError(f"unknown key {key!r} (allowed: {', '.join(KEYS)})", opt)
    if y is not None and y == x:
        raise UserError(f"{y} is --x already; --y takes another swept key", "--y")
    swept = [k for k in KEYS if df[k].nunique(dropna=False) > 1]
    for opt, key in (("--x", x), ("--y", y)):
        if key is not None and key not in swept:
            raise UserError(f"{key} takes one value in study {study!r} (swept keys: {', '.join(swept) or 'none'})", opt)
    # the runs of a cell must differ by seed alone, or the cell would pool different configurations
    cell = [x] + ([y] if y else [])
    for key in swept:
        if key in cell or key == "seed":
            continue
        if (df.groupby(cell, dropna=False)[key].nunique(dropna=False) > 1).any():
            raise UserError(f"{key} also varies within a cell of study {study!r}; fix it with --where {key}=VALUE "
                            f"or plot it as --y", "--x")


def _order(values):
    vals = list(values)
    try:
        return sorted(vals, key=float)
    except (TypeError, ValueError):
        return sorted(vals, key=str)


def cells(df, x, y, metric):
    """List of dicts, one per (x, y) cell of the full grid of observed values."""
    xs = _order(df[x].unique())
    ys = _order(df[y].unique()) if y else [None]
    out = []
    for yv in ys:
        for xv in xs:
            sel = df[df[x] == xv] if yv is None else df[(df[x] == xv) & (df[y] == yv)]
            sel = runs(sel)
            every = scores(sel, metric)
            every = every[~np.isnan(every)]          # a finished run that did not measure the metric
            fin = every[np.isfinite(every)]
            med, lo, hi = median_ci(every)
            n_div = int((sel["status"] == DIVERGED).sum())
            rate, rlo, rhi = wilson(n_div, len(sel))
            row = {x: xv, "n_ok": len(fin), "n_diverged": n_div, "median": med, "lo": lo, "hi": hi,
                   "median_finished": median_ci(fin)[0], "fail_rate": rate, "fail_lo": rlo, "fail_hi": rhi}
            if y:
                row[y] = yv
            out.append(row)
    return out


def write_grid_report(store, study, x, y, metric, heatmap, out_dir, where=()):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from ..store.select import select
    x, metric = canonical(x), canonical(metric)
    y = canonical(y) if y is not None else None
    if heatmap and y is None:
        raise UserError("a heatmap needs --y", "--heatmap")
    current, stale = store.current()
    older = "".join("; " + note for note in stale_note(stale))
    try:
        df = select(current, study, where)
    except UserError as exc:
        raise UserError(str(exc) + older) from None
    if df.empty:
        raise UserError(f"no runs in study {study!r} match {' '.join(where)}{older}", "--where")
    _check(df, study, x, y, metric)
    table = pd.DataFrame(cells(df, x, y, metric))
    out = output_dir(out_dir)
    stem = file_stem(study, metric, x, *([y] if y else []), *where, *(["heatmap"] if heatmap else []))
    csv = out / f"{stem}.csv"
    table.to_csv(csv, index=False, float_format="%.6g")
    fig, ax = plt.subplots(figsize=(3.5, 2.8), constrained_layout=True)
    xs = _order(df[x].unique())
    numeric = _numeric(xs)
    if heatmap:
        ys = _order(df[y].unique())
        Z = np.array([[table[(table[x] == xv) & (table[y] == yv)]["median"].iloc[0] for xv in xs] for yv in ys])
        im = ax.imshow(np.ma.masked_invalid(Z), origin="lower", aspect="auto", cmap="viridis")
        for i, j in zip(*np.where(~np.isfinite(Z))):
            ax.text(j, i, "no runs" if np.isnan(Z[i, j]) else "half or more\ndiverged", ha="center", va="center",
                    fontsize=5, color="0.4")
        ax.set_xticks(range(len(xs)), [str(v) for v in xs], fontsize=6)
        ax.set_yticks(range(len(ys)), [str(v) for v in ys], fontsize=6)
        ax.set_ylabel(y, fontsize=8)
        cb = fig.colorbar(im, ax=ax)
        cb.set_label(f"median {metric}", fontsize=7)
        cb.ax.tick_params(labelsize=6)
    else:
        pos = np.array([float(v) for v in xs]) if numeric else np.arange(len(xs), dtype=float)
        groups = _order(df[y].unique()) if y else [None]
        for g, yv in enumerate(groups):
            sub = table if yv is None else table[table[y] == yv]
            sub = sub.set_index(x).loc[xs]
            lost = np.isposinf(sub["median"].to_numpy())
            sub = sub.replace([np.inf, -np.inf], np.nan)
            label = None if yv is None else f"{y}={yv}"
            if numeric:     # a line between ordered values, the CI as a band
                ax.plot(pos, sub["median"], marker="o", ms=3, lw=1, label=label)
                ax.fill_between(pos, sub["lo"], sub["hi"], alpha=0.2, lw=0)
                at = pos
            else:           # categories have no order between them: points with error bars, side by side
                at = pos + (g - (len(groups) - 1) / 2) * 0.8 / max(1, len(groups))
                med = sub["median"].to_numpy()
                err = error_bars(med, sub["lo"].to_numpy(), sub["hi"].to_numpy())
                ax.errorbar(at, med, yerr=err, fmt="o", ms=3, lw=0.8, capsize=2,
                            label=label)
            if lost.any():
                ax.plot(at[lost], np.ones(lost.sum()), "^", color="k", ms=4, transform=ax.get_xaxis_transform())
            empty = (sub["n_ok"] + sub["n_diverged"]).to_numpy() == 0
            if empty.any():
                ax.plot(at[empty], np.zeros(empty.sum()), "x", color="k", ms=4, transform=ax.get_xaxis_transform())
        if numeric and min(pos) > 0 and max(pos) / min(pos) > 20:
            ax.set_xscale("log")
        if not numeric:     # labels upright along their tick, so that long ones cannot overlap
            ax.set_xticks(pos, [str(v) for v in xs], fontsize=6, rotation=90)
            ax.set_xlim(-0.6, len(xs) - 0.4)
        ax.set_ylabel(f"{metric} (median of every seed, 95 % CI)", fontsize=7)
        if y:
            ax.legend(fontsize=6)
    ax.set_xlabel(x, fontsize=8)
    ax.tick_params(labelsize=6)
    ax.set_title(f"{study}: {metric}", fontsize=8)
    written = [csv]
    for ext in ("png", "pdf"):
        path = out / f"{stem}.{ext}"
        fig.savefig(path, dpi=200, metadata={"CreationDate": None} if ext == "pdf" else {"Software": None})
        written.append(path)
    plt.close(fig)
    return [f"wrote {p}" for p in written] + stale_note(stale)


def _numeric(values):
    try:
        [float(v) for v in values]
        return not any(isinstance(v, (bool, np.bool_)) for v in values)
    except (TypeError, ValueError):
        return False
