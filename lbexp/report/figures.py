"""Figures 2-4 of the paper over seeds: median and interquartile band of ||e(t)|| and ||f - Phi_hat(t)||."""

from functools import lru_cache
from pathlib import Path

import numpy as np

from ..status import Status
from .series import trajectory_norms

FIGURES = {"fig2": ("dnn", "dropout"), "fig3": ("period_0.2", "period_0.05"),
           "fig4": ("no_deactivation", "deactivation_1s")}
COLORS = ("tab:blue", "tab:red")


def error_bars(estimate, lo, hi):
    """matplotlib's yerr for intervals [lo, hi] around estimates: (2, n), never negative. An estimate
    that rounding puts 1e-16 outside its own interval, or a bound that is not finite, gets a bar of
    0 on that side, where matplotlib would refuse the figure (and the report with it)."""
    y, lo, hi = (np.asarray(v, dtype=float) for v in (estimate, lo, hi))
    with np.errstate(invalid="ignore"):
        below, above = y - lo, hi - y
    return np.vstack([np.where(np.isfinite(below), np.maximum(below, 0.0), 0.0),
                      np.where(np.isfinite(above), np.maximum(above, 0.0), 0.0)])


def norms(store, rid):
    """(t, ||e(t)||, ||f - Phi_hat(t)||) from a stored trajectory, read once per file version (the
    figures of a report read the DNN's runs four times): keyed on the file's size and mtime, so a
    trajectory restored or rerun is read again."""
    path = store.run_files.path("trajectories", rid, ".parquet")
    try:
        st = path.stat()
        stamp = (st.st_size, st.st_mtime_ns)
    except OSError:
        stamp = None                     # store.trajectory names what is wrong
    return _norms(str(store.root), rid, stamp)


@lru_cache(maxsize=4096)
def _norms(root, rid, stamp):
    from ..store import Store
    s = trajectory_norms(Store(root).trajectory_columns(rid))
    return tuple(np.asarray(s[k], dtype=float) for k in ("t", "e", "ferr"))


def _stretches(t, buckets):
    """The start index of each of `buckets` equal stretches of t, and each stretch's middle time."""
    edges = np.linspace(0, len(t), buckets + 1).astype(int)
    return edges[:-1], t[(edges[:-1] + edges[1:]) // 2]


def envelope(t, y, buckets):
    """(t, y) cut to the min and max of each of `buckets` equal stretches: what a panel `buckets`
    pixels wide shows of a curve of many more samples, spikes included, at a fraction of the points."""
    if len(y) <= 2 * buckets:
        return t, y
    starts, mid = _stretches(t, buckets)
    lo, hi = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    return np.repeat(mid, 2), np.column_stack([lo, hi]).ravel()


def band(store, rids):
    """t and (q25, median, q75) over runs of each norm."""
    series = [norms(store, r) for r in rids]
    t = series[0][0]
    E = np.vstack([s[1] for s in series])
    F = np.vstack([s[2] for s in series])
    return t, np.percentile(E, [25, 50, 75], axis=0), np.percentile(F, [25, 50, 75], axis=0)


def spread(t, lo, hi, buckets):
    """(t, lower, upper) of a band cut to `buckets` stretches: the least lower and the greatest upper
    value of each, so the band drawn covers every sample's."""
    if len(t) <= 2 * buckets:
        return t, lo, hi
    starts, mid = _stretches(t, buckets)
    return mid, np.minimum.reduceat(lo, starts), np.maximum.reduceat(hi, starts)


FIG_PIXELS = int(3.5 * 200)     # Figures 2-4: 3.5 in at 200 dpi


def paper_figures(store, df, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    written = []
    ok = df[df["status"] == Status.OK]
    for name, variants in FIGURES.items():
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 4.2), sharex=True, constrained_layout=True)
        for var, color in zip(variants, COLORS):
            sub = ok[ok["variant"] == var]
            if sub.empty:
                axes[0].text(0.5, 0.5, f"{var}: no finished runs", transform=axes[0].transAxes, ha="center")
                continue
            t, qe, qf = band(store, list(sub["run_id"]))
            ndiv = int((df[df["variant"] == var]["status"] == Status.DIVERGED).sum())
            label = f"{var} (n={len(sub)}" + (f", {ndiv} diverged)" if ndiv else ")")
            for ax, q in zip(axes, (qe, qf)):
                # drawn at the figure's pixel width (envelopes of the full-resolution quantiles)
                ax.fill_between(*spread(t, q[0], q[2], FIG_PIXELS), color=color, alpha=0.25, lw=0)
                ax.plot(*envelope(t, q[1], FIG_PIXELS), color=color, lw=0.9, label=label)
            row = sub.iloc[0]
            until, period = row["dropout.until"], row["dropout.period"]
            if period == period and period is not None:       # mark the dropout window and switch instants
                end = min(until, row["horizon"])
                for ax in axes:
                    ax.axvspan(0, end, color=color, alpha=0.05, lw=0)
                    if end / period <= 40:
                        for s in np.arange(period, end, period):
                            ax.axvline(s, color=color, lw=0.3, alpha=0.4)
        for ax, lab in zip(axes, (r"$\|e(t)\|$", r"$\|f - \hat\Phi(t)\|$")):
            ax.set_yscale("log")
            ax.set_ylabel(lab, fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0].legend(fontsize=6, loc="upper right")
        axes[1].set_xlabel("t (s)", fontsize=8)
        fig.suptitle(f"{name}: median and IQR over seeds", fontsize=8)
        for ext in ("png", "pdf"):
            path = Path(out) / f"{name}.{ext}"
            meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
            fig.savefig(path, dpi=200, metadata=meta)
            written.append(path)
        plt.close(fig)
    return written


def layer_figure(store, df, out, variants, name="layers"):
    """Per weight layer against time, the median over a variant's finished seeds of log10 ||d Phi / d V_j||
    (the learning diagnostics' layer table, core/learning.py): one heat map per variant, on one colour
    scale. Runs stored without a layer table are left out (a damaged one is an error); [] if no run has one."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    maps = []
    for var in variants:
        sub = df[(df["variant"] == var) & (df["status"] == Status.OK)] if "variant" in df else df[df["status"] == Status.OK]
        tabs = []
        for rid in sub["run_id"]:
            if not store.run_files.path("layers", rid, ".parquet").exists():
                continue          # stored before lbexp kept layer tables; a damaged one is its error, not left out
            tabs.append(store.layers(rid))
        if not tabs:
            continue
        cols = [c for c in tabs[0].columns if c.startswith("jac_")]
        with np.errstate(divide="ignore"):
            stack = np.stack([np.log10(t[cols].to_numpy()) for t in tabs])
        maps.append((var, len(tabs), tabs[0]["t"].to_numpy(), np.median(stack, axis=0).T))
    if not maps:
        return []
    finite = np.concatenate([m[3][np.isfinite(m[3])] for m in maps])
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
    fig, axes = plt.subplots(1, len(maps), figsize=(3.6 * len(maps), 3.0), squeeze=False, constrained_layout=True)
    for ax, (var, n, t, img) in zip(axes[0], maps):
        im = ax.imshow(np.where(np.isfinite(img), img, lo), aspect="auto", origin="lower", vmin=lo, vmax=hi,
                       extent=(t[0], t[-1], -0.5, img.shape[0] - 0.5), cmap="viridis", interpolation="nearest")
        ax.set_title(f"{var} (n={n})", fontsize=8)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.set_ylabel("weight layer j (0: input)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.9).set_label(r"median $\log_{10}\|\partial\Phi/\partial V_j\|_F$",
                                                                fontsize=8)
    return save_png_pdf(fig, out, name, 150)


def save_png_pdf(fig, out, stem, dpi):
    """fig as out/stem.png and .pdf, without the timestamps that would make a regenerated report
    differ byte for byte; closes it; returns the two paths."""
    import matplotlib.pyplot as plt
    written = []
    for ext in ("png", "pdf"):
        path = Path(out) / f"{stem}.{ext}"
        fig.savefig(path, dpi=dpi, metadata={"CreationDate": None} if ext == "pdf" else {"Software": None})
        written.append(path)
    plt.close(fig)
    return written


def profile_figure(df, out, variants, metrics, name="profiles"):
    """Performance profiles (Agarwal et al. 2021): per metric, per variant, the fraction of its seeds
    whose metric is <= tau, over tau (log scale). Every seed counts: a diverged run is never <= tau,
    so a curve levels off at one minus the failure rate."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from .outcomes import scores
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics), 3.0), squeeze=False, constrained_layout=True)
    cmap = plt.get_cmap("tab10")
    for ax, m in zip(axes[0], metrics):
        for i, var in enumerate(variants):
            sub = df[df["variant"] == var]
            x = np.sort(scores(sub, m)) if len(sub) else np.array([])
            fin = x[np.isfinite(x)]
            if not fin.size:
                continue
            frac = np.arange(1, fin.size + 1) / x.size
            ax.step(fin, frac, where="post", color=cmap(i % 10), lw=1.1 if var in ("dnn", "dropout") else 0.7,
                    label=f"{var} (n={x.size})")
        ax.set_xscale("log")
        # labels at 1, 2 and 5 of each decade: a range within one decade still has some, and none overlap
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylim(0, 1.02)
        ax.set_xlabel(f"tau ({m})", fontsize=8)
        ax.set_ylabel(f"fraction of seeds with {m} <= tau", fontsize=8)
        ax.tick_params(which="both", labelsize=7)
        ax.grid(alpha=0.3, lw=0.5)
    axes[0][0].legend(fontsize=6, loc="lower right")
    fig.suptitle("Performance profiles over seeds (diverged runs never reach tau)", fontsize=8)
    return save_png_pdf(fig, out, name, 130)
