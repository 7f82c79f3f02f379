"""Figures 2-4 of the paper over seeds: median and interquartile band of ||e(t)|| and ||f - Phi_hat(t)||."""

from pathlib import Path

import numpy as np

FIGURES = {"fig2": ("dnn", "dropout"), "fig3": ("period_0.2", "period_0.05"),
           "fig4": ("no_deactivation", "deactivation_1s")}
COLORS = ("tab:blue", "tab:red")


def norms(store, rid):
    """(t, ||e(t)||, ||f - Phi_hat(t)||) from a stored trajectory."""
    from .runs import trajectory_norms
    s = trajectory_norms(store.trajectory(rid))
    return s["t"], s["e"], s["ferr"]


def band(store, rids):
    """t and (q25, median, q75) over runs of each norm."""
    series = [norms(store, r) for r in rids]
    t = series[0][0]
    E = np.vstack([s[1] for s in series])
    F = np.vstack([s[2] for s in series])
    return t, np.percentile(E, [25, 50, 75], axis=0), np.percentile(F, [25, 50, 75], axis=0)


def paper_figures(store, df, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    written = []
    ok = df[df["status"] == "ok"]
    for name, variants in FIGURES.items():
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 4.2), sharex=True, constrained_layout=True)
        for var, color in zip(variants, COLORS):
            sub = ok[ok["variant"] == var]
            if sub.empty:
                axes[0].text(0.5, 0.5, f"{var}: no finished runs", transform=axes[0].transAxes, ha="center")
                continue
            t, qe, qf = band(store, list(sub["run_id"]))
            ndiv = int((df[df["variant"] == var]["status"] == "diverged").sum())
            label = f"{var} (n={len(sub)}" + (f", {ndiv} diverged)" if ndiv else ")")
            for ax, q in zip(axes, (qe, qf)):
                ax.fill_between(t, q[0], q[2], color=color, alpha=0.25, lw=0)
                ax.plot(t, q[1], color=color, lw=0.9, label=label)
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
