"""Reports on single runs: `lbexp diff A B` (what differs: config, metrics, trajectories) and
`lbexp plot RUN_ID...` (trajectories overlaid). From the store alone."""

import math
from pathlib import Path

import numpy as np

from ..record.columns import METRICS, flatten_stored
from ..status import Status
from . import output_dir
from .figures import layer_figure, save_png_pdf
from .series import trajectory_norms

# what is overlaid, from a stored trajectory: (column prefix or name, label)
NORMS = (("e", r"$\|e\|$"), ("ferr", r"$\|f - \hat\Phi\|$"), ("u", r"$\|u\|$"), ("theta_norm", r"$\|\hat\theta\|$"))


def show(store, run_id):
    """One stored run as the text `lbexp show` prints: its status, resolved config and labels, then
    its digests, metrics and provenance (a failed run: its error and traceback, its config). The
    caller escapes control characters (cli.app.printable): these are a store's own strings."""
    import yaml

    from ..record.columns import DIGEST_COLUMNS, PROVENANCE
    rid = store.run_id_of(run_id)
    labels = store.labels_of(rid)
    fails = store.failures()
    if rid in fails:
        body = fails[rid]
        return [f"run_id: {rid}\nstatus: failed\nerror: {body.get('error')}\n\n{body.get('traceback', '')}",
                yaml.safe_dump({"config": body.get("cfg"), **labels}, sort_keys=False)]
    df = store.summary()
    row = df[df["run_id"] == rid].iloc[0]
    cfg = store.config(rid)               # read before anything is printed: a corrupt file is one line
    out = [f"run_id: {rid}\nstatus: {row['status']}", yaml.safe_dump({"config": cfg, **labels}, sort_keys=False)]
    for title, keys in (("digests", DIGEST_COLUMNS), ("metrics", METRICS), ("provenance", PROVENANCE)):
        out.append(yaml.safe_dump({title: {k: _scalar(row[k]) for k in keys}}, sort_keys=False))
    return out


def _scalar(v):
    """A stored value as YAML prints it: a Python scalar, NaN as null."""
    if hasattr(v, "item"):
        v = v.item()
    return None if isinstance(v, float) and math.isnan(v) else v


def first_difference(ta, tb, tol):
    """The first sample time at which two trajectories differ by more than tol (relative to the
    larger magnitude, absolute near 0) in any column, or None; NaN equals NaN."""
    a, b = ta.to_numpy(), tb.to_numpy()
    k = min(len(a), len(b))
    a, b = a[:k], b[:k]
    both_nan = np.isnan(a) & np.isnan(b)
    with np.errstate(invalid="ignore"):
        far = ~both_nan & ~(np.abs(a - b) <= tol * np.maximum(1.0, np.maximum(np.abs(a), np.abs(b))))
    rows = np.flatnonzero(far.any(axis=1))
    if len(rows):
        return float(a[rows[0], 0]) if not math.isnan(a[rows[0], 0]) else float(b[rows[0], 0])
    return None if len(ta) == len(tb) else float(a[-1, 0])


def _figure(series, labels, title, stem, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(NORMS), 1, figsize=(4.0, 6.0), sharex=True, constrained_layout=True)
    for s, label in zip(series, labels):
        for ax, (key, ylab) in zip(axes, NORMS):
            ax.plot(s["t"], s[key], lw=0.8, label=label)
            ax.set_ylabel(ylab, fontsize=8)
            ax.tick_params(labelsize=7)
    for ax, (key, _) in zip(axes, NORMS):
        if key != "theta_norm":
            ax.set_yscale("log")
    axes[0].legend(fontsize=6, loc="upper right")
    axes[-1].set_xlabel("t (s)", fontsize=8)
    fig.suptitle(title, fontsize=8)
    return save_png_pdf(fig, out, stem, 200)


def _csv(series, labels, stem, out):
    import pandas as pd
    cols = {}
    for s, label in zip(series, labels):
        for key, _ in NORMS:
            cols[f"{label}:{key}"] = pd.Series(s[key])
        cols.setdefault("t", pd.Series(s["t"]))
    path = Path(out) / f"{stem}.csv"
    pd.DataFrame({"t": cols.pop("t"), **cols}).to_csv(path, index=False, float_format="%.17g")
    return path


def diff(store, a, b, out_dir, tol=1e-9):
    """Lines for the user, and the files written: the config keys that differ (only those), the
    metrics side by side with b - a, the first time the trajectories differ beyond `tol`, and an
    overlay of the four norms (PNG, PDF, CSV)."""
    a, b = store.run_id_of(a), store.run_id_of(b)
    summary = store.summary().set_index("run_id")
    for rid in (a, b):
        if rid not in summary.index:
            from ..errors import UserError
            raise UserError(f"run {rid} failed: it has no metrics or trajectory (lbexp show {rid})", "run_id")
    out = output_dir(out_dir)
    ca, cb = ({**flatten_stored({k: v for k, v in cfg.items() if k != "digests"}),
               **{f"digest.{k}": v for k, v in (cfg.get("digests") or {}).items()}}
              for cfg in (store.config(a), store.config(b)))
    lines = [f"A = {a}   B = {b}", "", "config (only what differs):"]
    keys = sorted(k for k in set(ca) | set(cb) if ca.get(k) != cb.get(k))
    lines += [f"  {k:28s} {ca.get(k)!s:>16}  {cb.get(k)!s:>16}" for k in keys] or ["  (none)"]
    lines += ["", f"  {'metric':28s} {'A':>16}  {'B':>16}  {'B - A':>12}"]
    ra, rb = summary.loc[a], summary.loc[b]
    lines.append(f"  {'status':28s} {ra['status']:>16}  {rb['status']:>16}")
    for m in METRICS:
        va, vb = float(ra[m]), float(rb[m])
        lines.append(f"  {m:28s} {va:16.6g}  {vb:16.6g}  {vb - va:12.4g}")
    ta, tb = store.trajectory(a), store.trajectory(b)
    t = first_difference(ta, tb, tol)
    lines += ["", "trajectories identical within tol" if t is None else
              f"trajectories first differ by more than {tol:g} (relative) at t = {t:g} s"]
    stem = f"diff_{a[:8]}_{b[:8]}"
    series = [trajectory_norms(ta), trajectory_norms(tb)]
    written = _figure(series, [f"A {a[:8]}", f"B {b[:8]}"], f"diff A {a[:8]} B {b[:8]}", stem, out)
    written.append(_csv(series, ["A", "B"], stem, out))
    return lines + [""] + [f"wrote {p}" for p in written]


def plot(store, rids, out_dir):
    """The four norms of each run against time, overlaid (PNG, PDF, CSV); lines for the user."""
    rids = [store.run_id_of(r) for r in rids]
    out = output_dir(out_dir)
    series = [trajectory_norms(store.trajectory_columns(r)) for r in rids]
    stem = "plot_" + "_".join(r[:8] for r in rids[:4]) + (f"_and_{len(rids) - 4}" if len(rids) > 4 else "")
    written = _figure(series, [r[:8] for r in rids], f"{len(rids)} run(s)", stem, out)
    written.append(_csv(series, [r[:8] for r in rids], stem, out))
    # each run's layers' Jacobian norms against time (the learning diagnostics), where stored
    import pandas as pd

    one = pd.DataFrame({"run_id": rids, "status": Status.OK, "variant": [r[:8] for r in rids]})
    written += layer_figure(store, one, out, [r[:8] for r in rids], name=stem + "_layers")
    return [f"wrote {p}" for p in written]
