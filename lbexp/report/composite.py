"""`lbexp report composite`: the composite Lb-DNN paper's Table I (arXiv 2311.13056) over seeds
(experiment=composite_main or composite_authors), beside the paper's single run.

- Table I over seeds: per arm, every seed counted (a diverged run is the worst outcome,
  report/outcomes.py), the median and quartiles of each column in the paper's units;
- paired by seed, the paper's claims (the composite law against the tracking-error-based one:
  about 50 % lower e_rms on [50, 100] s and 72 % lower test-set error at the final time) and the
  baselines, each a Holm family of its own (report/stats.paired_table);
- Gamma's smallest eigenvalue over time (lambda_min, the trajectory's gamma_min samples): does
  the forgetting factor keep Gamma away from singular?
No new runs.
"""

import math

import numpy as np

from ..errors import UserError
from ..status import Status
from . import fmt, fmt_pct, output_dir, stale_note
from .levels import ALPHA
from .outcomes import DIVERGED, runs, scores
from .stats import check_unique, family_sizes, paired_table, pairs_note

DEG = 180.0 / math.pi
ARMS = ("comp_traditional", "comp_composite", "comp_observer", "comp_feedback", "comp_frozen")
NAMES = {"comp_traditional": "Tracking error-based", "comp_composite": "Composite", "comp_observer": "Observer-based",
         "comp_feedback": "Nonlinear PD (feedback)", "comp_frozen": "Frozen network"}
# Table I's columns: (metric, heading, scale to the paper's unit)
COLUMNS = (("e_rms_steady", "e_rms on [50, 100] s (deg)", DEG), ("u_rms", "u_rms (Nm)", 1.0),
           ("ferr_rms_steady", "f error on the trajectory (rad/s^2)", 1.0),
           ("testset_ferr", "mean f error on the test set at T (rad/s^2)", 1.0))
# the paper's Table I, one run of its code (None: N/A there); nonlinear MPC is not run here
PAPER = {"comp_traditional": (0.629, 10.100, 0.430, 1.215), "comp_composite": (0.308, 7.962, 0.131, 0.260),
         "comp_observer": (0.310, 10.612, 0.204, None), "comp_feedback": (3.142, 6.642, None, None)}
# the Holm families, fixed before any data is read: (name, [(base, other)], metrics)
FAMILIES = (
    ("the paper's claims", [("comp_traditional", "comp_composite")],
     ("e_rms_steady", "ferr_rms_steady", "testset_ferr", "u_rms")),
    ("against the baselines", [("comp_observer", "comp_composite"), ("comp_feedback", "comp_composite"),
                               ("comp_feedback", "comp_traditional")], ("e_rms_steady", "ferr_rms_steady", "u_rms")),
    ("does the network learn", [("comp_frozen", "comp_traditional"), ("comp_frozen", "comp_composite")],
     ("e_rms_steady", "ferr_rms_steady", "testset_ferr")),
)
CLAIMS = {"e_rms_steady": 50.0, "testset_ferr": 72.04}
# Table II: (depth, width) -> the paper's percent decrease, composite against tracking error-based, of
# e_rms (steady), u_rms, the f error on the trajectory and the test-set error (one run each)
TABLE2 = {(3, 3): (56.97, -6.14, 67.77, 85.29), (4, 3): (89.87, -13.33, 90.58, 55.024),
          (4, 4): (54.85, -2.87, 68.93, 79.64), (5, 5): (53.69, -1.99, 66.87, 72.04),
          (5, 10): (12.41, -0.235, 32.13, 89.07), (10, 10): (47.34, 9.75, 90.22, 92.15)}
TABLE2_METRICS = ("e_rms_steady", "u_rms", "ferr_rms_steady", "testset_ferr")


def _quartiles(x):
    x = np.asarray(x, float)
    if not len(x):
        return (math.nan,) * 3
    q = np.quantile(np.where(np.isinf(x), np.inf, x), [0.25, 0.5, 0.75], method="linear") if np.all(np.isfinite(x)) \
        else np.array([np.quantile(x, v, method="inverted_cdf") for v in (0.25, 0.5, 0.75)])
    return tuple(float(v) for v in q)


def table(sides):
    rows = []
    for v in ARMS:
        s = sides.get(v)
        if s is None:
            continue
        row = {"variant": v, "runs": len(s), "diverged": int((s["status"] == DIVERGED).sum())}
        for metric, _, scale in COLUMNS:
            lo, med, hi = _quartiles(scores(s, metric) * scale)
            row[metric] = med
            row[metric + "_q1"], row[metric + "_q3"] = lo, hi
        rows.append(row)
    return rows


def paired(sides):
    out = []
    for name, comps, metrics in FAMILIES:
        pairs = [({"family": name, "base": b, "other": o}, sides[b], sides[o]) for b, o in comps if b in sides and o in sides]
        if pairs:
            out += paired_table(pairs, list(metrics))
    return out


def gamma_curve(store, df):
    """(t, median, q1, q3, runs) of lambda_min(Gamma(t)) over the composite arm's finished runs."""
    ok = df[(df["variant"] == "comp_composite") & (df["status"] == Status.OK)]
    curves, t = [], None
    for rid in ok["run_id"]:
        tr = store.trajectory(rid)
        if tr is None or "gamma_min" not in tr.columns:
            continue
        sel = tr["gamma_min"].notna()
        t = tr["t"][sel].to_numpy()
        curves.append(tr["gamma_min"][sel].to_numpy())
    if not curves:
        return None
    n = min(len(c) for c in curves)
    Y = np.array([c[:n] for c in curves])
    # order statistics, not interpolation: a run whose Gamma lost definiteness holds -inf
    q = [np.quantile(Y, v, axis=0, method="inverted_cdf") for v in (0.25, 0.5, 0.75)]
    return t[:n], q[1], q[0], q[2], len(curves)


def _gamma_figure(curve, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .figures import save_png_pdf
    t, med, q1, q3, n = curve
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.fill_between(t, np.maximum(q1, 1e-300), np.maximum(q3, 1e-300), alpha=0.3, label="quartiles")
    ax.plot(t, np.maximum(med, 1e-300), label=f"median over {n} seeds")
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\lambda_{\min}(\Gamma(t))$")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_png_pdf(fig, out, "composite_gamma", 150)


def _verdict(r):
    claim = CLAIMS.get(r["metric"])
    where = ""
    if claim is not None and np.isfinite(r["lo"]) and np.isfinite(r["hi"]):
        inside = r["lo"] <= claim <= r["hi"]
        where = (f" The paper's {claim:g} % is {'inside' if inside else 'outside'} that interval"
                 + ("." if inside else f": the claim {'overstates' if claim > r['hi'] else 'understates'} "
                                        "the improvement over seeds."))
    return (f"- `{r['metric']}`: composite against tracking error-based, effect {fmt_pct(r['effect'])} % "
            f"[{fmt_pct(r['lo'])}, {fmt_pct(r['hi'])}] ({pairs_note(r)}), Holm p {fmt(r['p_holm'], 3)} "
            f"within its family.{where}")


def _markdown(rows, prs, study, curve, gm):
    out = [f"# The composite Lb-DNN's Table I over seeds (study `{study}`)", "",
           "Each arm over every seed: the median [first, third quartile] of each column, a diverged run counted "
           "as the worst outcome (inf). The paper's column is its code's single run (arXiv 2311.13056, Table I); "
           "nonlinear MPC is not run here (docs/composite.md).", "",
           "| arm | runs | diverged | " + " | ".join(h for _, h, _ in COLUMNS) + " |", "|---" * (3 + len(COLUMNS)) + "|"]
    for r in rows:
        cells = [f"{fmt(r[m], 3)} [{fmt(r[m + '_q1'], 3)}, {fmt(r[m + '_q3'], 3)}]" for m, _, _ in COLUMNS]
        out.append(f"| {NAMES[r['variant']]} (`{r['variant']}`) | {r['runs']} | {r['diverged']} | " + " | ".join(cells) + " |")
        if r["variant"] in PAPER:
            out.append("| the paper (one run) | 1 | | " + " | ".join("N/A" if v is None else f"{v:g}"
                                                                   for v in PAPER[r["variant"]]) + " |")
    claims = [r for r in prs if r["family"] == FAMILIES[0][0]]
    out += ["", "## The paper's claims, paired by seed", ""] + [_verdict(r) for r in claims]
    out += ["", "## Every paired comparison", "",
            "Improvement of `other` over `base`: per seed the log ratio log(base / other) (+inf where only the base "
            "diverged, -inf where only the other did, 0 where both did), its Hodges-Lehmann shift as a percent, the "
            f"95 % interval that inverts the Wilcoxon signed-rank test (it excludes 0 exactly where p < {ALPHA:g}), p "
            "Holm-adjusted within its family, McNemar's on the divergences. The families, fixed in "
            "lbexp/report/composite.py before any data is read: "
            + "; ".join(f"**{name}** ({family_sizes(prs).get(name, 0)} tests)" for name, _, _ in FAMILIES) + ".", "",
            "| family | base | other | metric | pairs | effect % | 95 % CI | Holm p | McNemar Holm p |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in prs:
        out.append(f"| {r['family']} | {r['base']} | {r['other']} | `{r['metric']}` | {pairs_note(r)} | "
                   f"{fmt_pct(r['effect'])} | [{fmt_pct(r['lo'])}, {fmt_pct(r['hi'])}] | {fmt(r['p_holm'], 3)} | "
                   f"{fmt(r['mcnemar_holm'], 3)} |")
    out += ["", "## Does the forgetting keep Gamma away from singular?", ""]
    if curve is None:
        out.append("No composite run with a lambda_min trajectory.")
    else:
        t, med, q1, q3, n = curve
        out.append(f"lambda_min(Gamma(t)) over the composite arm's {n} finished runs (composite_gamma.png): median "
                   f"{med[0]:.3g} at t = {t[0]:g} s, {med[len(med) // 2]:.3g} at {t[len(t) // 2]:g} s and "
                   f"{med[-1]:.3g} at {t[-1]:g} s (quartiles at the end [{q1[-1]:.3g}, {q3[-1]:.3g}]).")
        out.append(f"Runs whose Gamma lost positive definiteness on the sample grid: {gm['indefinite']} of {gm['runs']}; "
                   f"the largest norm(Gamma) over all runs: {gm['norm_max']:.6g} (kappa_0 bounds it).")
    return "\n".join(out)


def arch_rows(df):
    """Table II over seeds: per architecture (network.depth, network.width), composite against
    tracking error-based, paired by seed; one Holm family (the table)."""
    pairs = []
    for (d, w), g in df.groupby(["network.depth", "network.width"]):
        sides = {v: runs(g[g["variant"] == v]).set_index("seed") for v in ("comp_traditional", "comp_composite")}
        if all(len(x) for x in sides.values()):
            pairs.append(({"depth": int(d), "width": int(w), "family": "Table II"}, sides["comp_traditional"],
                          sides["comp_composite"]))
    rows = paired_table(pairs, list(TABLE2_METRICS))
    for r in rows:
        paper = TABLE2.get((r["depth"], r["width"]))
        r["paper_pct"] = paper[TABLE2_METRICS.index(r["metric"])] if paper else math.nan
    return rows


def _arch_markdown(rows, study):
    out = [f"# Table II over seeds (study `{study}`)", "",
           "Per architecture, the composite law's improvement over the tracking-error-based law: per seed the log "
           "ratio log(base / other), its Hodges-Lehmann shift as a percent, the 95 % interval that inverts the "
           f"signed-rank test (it excludes 0 exactly where p < {ALPHA:g}), p Holm-adjusted within one family declared "
           f"before the data, the table ({rows[0]['family_size'] if rows else 0} tests); beside it the paper's "
           "percent decrease (one run).", "",
           "| layers | neurons | metric | pairs | effect % | 95 % CI | Holm p | the paper % | inside |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        inside = "n/a" if not (np.isfinite(r["lo"]) and np.isfinite(r["hi"])) else \
            ("yes" if r["lo"] <= r["paper_pct"] <= r["hi"] else "no")
        out.append(f"| {r['depth']} | {r['width']} | `{r['metric']}` | {pairs_note(r)} | {fmt_pct(r['effect'])} | "
                   f"[{fmt_pct(r['lo'])}, {fmt_pct(r['hi'])}] | {fmt(r['p_holm'], 3)} | {r['paper_pct']:g} | {inside} |")
    return "\n".join(out)


def write_composite_report(store, study, out_dir, arch_study=None):
    import pandas as pd
    summary, stale = store.current()
    df = summary[summary["study"] == study]
    missing = [v for v in ("comp_traditional", "comp_composite") if v not in set(df["variant"])]
    if missing:
        raise UserError(f"study {study!r} lacks variants {', '.join(missing)}; run: lbexp run --multirun "
                        "experiment=composite_main 'seed=range(0,100)'"
                        + (f" study={study}" if study != "composite_main" else ""), "--study")
    arch = None if arch_study is None else summary[summary["study"] == arch_study]
    if arch is not None and arch.empty:           # refused before anything is written
        raise UserError(f"no runs of study {arch_study!r}; run: lbexp run --multirun experiment=composite_arch "
                        "'seed=range(0,10)'", "--arch-study")
    sides = {v: runs(df[df["variant"] == v]).set_index("seed") for v in ARMS if v in set(df["variant"])}
    for v, side in sides.items():       # before anything is written
        check_unique(side, {"study": study, "variant": v})
    if arch is not None:
        for key, g in runs(arch).groupby(["network.depth", "network.width", "variant"]):
            check_unique(g.set_index("seed"), {"study": arch_study, "shape": f"{key[0]} x {key[1]}", "variant": key[2]})
    out = output_dir(out_dir)
    rows, prs = table(sides), paired(sides)
    comp = runs(df[df["variant"] == "comp_composite"])
    gm = {"runs": len(comp), "indefinite": int((comp["gamma_min"] <= 0).sum()),
          "norm_max": float(comp["gamma_norm_max"].max()) if len(comp) else math.nan}
    curve = gamma_curve(store, df)
    written = []
    if curve is not None:
        written += _gamma_figure(curve, out)
    (out / "composite.md").write_text(_markdown(rows, prs, study, curve, gm) + "\n")
    if arch is not None:
        ar = arch_rows(arch)
        (out / "arch.md").write_text(_arch_markdown(ar, arch_study) + "\n")
        pd.DataFrame(ar)[["depth", "width", "metric", "n", "failures", "effect", "lo", "hi", "p_holm", "paper_pct"]] \
            .to_csv(out / "arch.csv", index=False, float_format="%.6g")
        written += [out / "arch.md", out / "arch.csv"]
    pd.DataFrame(rows).to_csv(out / "table1.csv", index=False, float_format="%.6g")
    cols = ["family", "base", "other", "metric", "n", "failures", "effect", "lo", "hi", "p", "p_holm", "mcnemar_holm",
            "family_size"]
    pd.DataFrame(prs)[cols].to_csv(out / "paired.csv", index=False, float_format="%.6g")
    return [f"wrote {out / n}" for n in ("composite.md", "table1.csv", "paired.csv")] + \
        [f"wrote {p}" for p in written] + stale_note(stale)
