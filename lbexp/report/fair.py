"""`lbexp report fair`: the fair comparison (lbexp tune experiment=fair_table1), from the store.

Reads the plan `STORE/tune/fair-STUDY.json` (which trial each controller is judged at), the
Optuna studies beside it (every trial, for the Pareto fronts) and the held-out runs (labels
STUDY / CONTROLLER_paper, CONTROLLER_tuned). Writes fair.md, fair.csv, paired.csv, pareto.png.
"""

import math

import numpy as np

from ..errors import UserError
from ..record.columns import shown_in
from . import fmt, output_dir, stale_note
from .stats import beats, median_ci, paired_table

METRICS = shown_in("paired")
WHAT = {"e_rms": "tracking error", "ferr_rms": "function approximation error", "u_paper": "control effort"}
ALPHA = 0.05


def _plan(store, study):
    from ..config.validate import check_label
    check_label("--study", study, "study")       # it names the plan's file
    plan = store.tune.read_plan(study)
    if plan is None:
        raise UserError(f"no fair comparison {study!r} in {store.root}; run: lbexp tune experiment=fair_table1",
                        "--study")
    return plan


def _trials(store, name):
    """The completed trials of a tuning study."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=name, storage=f"sqlite:///{store.tune.studies_db()}")
    return [tr for tr in study.get_trials(deepcopy=False) if tr.state == TrialState.COMPLETE]


def _front(points):
    """Indices of the points (x, y) that no other point dominates (both lower or equal, one lower)."""
    out = []
    for i, (x, y) in enumerate(points):
        if not any((a <= x and b <= y) and (a < x or b < y) for j, (a, b) in enumerate(points) if j != i):
            out.append(i)
    return out


def write_fair_report(store, study, out_dir):
    import pandas as pd
    plan = _plan(store, study)
    runs, stale = store.current()
    df = runs[runs["study"] == study]
    ctls = list(plan.controllers)
    rows, frames = [], {}
    for ctl in ctls:
        for kind in ("paper", "tuned"):
            sub = df[df["variant"] == f"{ctl}_{kind}"]
            if sub.empty:
                raise UserError(f"study {study!r} has no runs of {ctl}_{kind}; run lbexp tune experiment=fair_table1",
                                "--study")
            ok = sub[sub["status"] == "ok"].set_index("seed")
            frames[(ctl, kind)] = ok
            g = getattr(plan.controllers[ctl], kind)
            r = {"controller": ctl, "gains": kind, "ke": g["ke"], "ks": g["ks"], "gamma": g["gamma"],
                 "seeds": len(sub), "diverged": int((sub["status"] == "diverged").sum())}
            for m in METRICS:
                med, lo, hi = median_ci(ok[m].to_numpy()) if len(ok) >= 2 else (math.nan,) * 3
                r[f"{m}_median"], r[f"{m}_lo"], r[f"{m}_hi"] = med, lo, hi
            rows.append(r)
    # the first two controllers are the comparison; any further ones are null baselines both must beat
    base, other = ctls[0], ctls[1] if len(ctls) > 1 else ctls[0]
    nulls = ctls[2:]
    pairs = [({"comparison": f"{other} vs {base}, tuned gains"}, frames[(base, "tuned")], frames[(other, "tuned")]),
             ({"comparison": f"{other} vs {base}, paper gains"}, frames[(base, "paper")], frames[(other, "paper")])]
    pairs += [({"comparison": f"{c}: tuned vs paper gains"}, frames[(c, "paper")], frames[(c, "tuned")]) for c in ctls]
    pairs += [({"comparison": f"{c} vs {nv}, tuned gains"}, frames[(nv, "tuned")], frames[(c, "tuned")])
              for c in (base, other) for nv in nulls]
    paired = paired_table(pairs, METRICS)
    out = output_dir(out_dir)
    lines = _markdown(plan, rows, paired, base, other, nulls)
    (out / "fair.md").write_text("\n".join(lines) + "\n")
    pd.DataFrame(rows).to_csv(out / "fair.csv", index=False, float_format="%.6g")
    pd.DataFrame(paired).to_csv(out / "paired.csv", index=False, float_format="%.6g")
    fig = _pareto_figure(store, plan, frames, out)
    return [f"wrote {out / n}" for n in ("fair.md", "fair.csv", "paired.csv")] + [f"wrote {fig}"] + \
        [line for line in lines if line.startswith(("- **", "- warning"))] + stale_note(stale)


def _bounds(plan):
    """Lines flagging each chosen trial's parameters within 1 % of a search bound (tune.at_bounds)."""
    out = []
    for ctl, entry in plan.controllers.items():
        for k, side, v in entry.at_bounds:
            out.append(f"- warning: {ctl}'s chosen {k} = {v:.4g} sits at the {side} bound of its search range (within "
                       "1 % of the range): the range, not the controller, may be deciding its verdicts")
    return out


def _markdown(plan, rows, paired, base, other, nulls=()):
    t0, t1 = plan.tuning_seeds
    h0, h1 = plan.heldout_seeds
    objs = " and ".join(f"{plan.statistic} {m}" for m in plan.objectives)
    b = plan.budget
    out = [f"# A fair comparison (study `{plan.study}`)", "",
           f"Each controller's gains were tuned alone with the same budget: {plan.trials} Optuna trials on {objs} "
           f"over the tuning seeds {t0}..{t1}. "
           + (f"With two objectives, each controller is judged at the Pareto trial of lowest {plan.objectives[0]} whose "
              f"{b['objective']} does not exceed the {b['controller']}'s at the paper gains on the tuning seeds "
              f"({b['value']:.4g}). " if len(plan.objectives) > 1 else "")
           + f"All are judged on the held-out seeds {h0}..{h1}, which the tuning never saw, paired by seed.", "",
           "| controller | gains | k_e | k_s | Gamma | seeds | diverged | " + " | ".join(
               f"{m} median [95 % CI]" for m in METRICS) + " |",
           "|---|---|---|---|---|---|---|" + "---|" * len(METRICS)]
    for r in rows:
        gam = " then ".join(f"{g:.4g}" for g in r["gamma"])
        out.append(f"| {r['controller']} | {r['gains']} | {r['ke']:.4g} | {r['ks']:.4g} | {gam} | {r['seeds']} | "
                   f"{r['diverged']} | " + " | ".join(
                       f"{fmt(r[f'{m}_median'], 3)} [{fmt(r[f'{m}_lo'], 3)}, {fmt(r[f'{m}_hi'], 3)}]" for m in METRICS)
                   + " |")
    out += ["", "Paired improvements (percent of the first named's value, positive = the second is lower), "
            "bootstrap 95 % CI of the median, Wilcoxon p, Holm-corrected over the whole table:", "",
            "| comparison | metric | n | median % [95 % CI] | p | p (Holm) |", "|---|---|---|---|---|---|"]
    for p in paired:
        out.append(f"| {p['comparison']} | {p['metric']} | {p['n']} | {fmt(p['median'], 1)} "
                   f"[{fmt(p['lo'], 1)}, {fmt(p['hi'], 1)}] | {p['p']:.2g} | {p['p_holm']:.2g} |")
    out += ["", "## Verdicts: tuned against tuned", ""]
    for m in METRICS:
        p = next(q for q in paired if q["comparison"].endswith("tuned gains") and q["metric"] == m)
        sig = p["n"] >= 2 and not math.isnan(p["p_holm"]) and p["p_holm"] < ALPHA
        if sig:
            better = other if p["median"] > 0 else base
            verdict = f"{better} is significantly better"
        else:
            verdict = "no significant difference"
        out.append(f"- **{WHAT[m]} ({m})**: {verdict}: {other} vs {base} {p['median']:+.1f} % "
                   f"[{fmt(p['lo'], 1)}, {fmt(p['hi'], 1)}], Holm-corrected p = {p['p_holm']:.2g} (n = {p['n']}).")
    if nulls:
        out += ["", "## Against the null baselines, each at its own tuned k_e, k_s", ""]
        for c in (base, other):
            for m in METRICS:
                parts = []
                for nv in nulls:
                    p = next(q for q in paired if q["comparison"] == f"{c} vs {nv}, tuned gains" and q["metric"] == m)
                    parts.append(f"{beats(p, ALPHA)} {nv} ({p['median']:+.1f} % [{fmt(p['lo'], 1)}, {fmt(p['hi'], 1)}], "
                                 f"Holm p = {p['p_holm']:.2g})")
                out.append(f"- **{c}, {WHAT[m]} ({m})**: " + "; ".join(parts) + ".")
    bounds = _bounds(plan)
    if bounds:
        out += ["", "## Chosen trials at a search bound", ""] + bounds
    out += ["", "Figure: `pareto.png`, each controller's trials (tuning seeds) in e_rms against u_paper, its front, "
            "its paper-gain point and the trial it is judged at."]
    return out


def _pareto_figure(store, plan, frames, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for (ctl, entry), color in zip(plan.controllers.items(), ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")):
        trials = _trials(store, entry.study)
        pts = []
        for tr in trials:
            ps = tr.user_attrs.get("per_seed", {})
            if "e_rms" in ps and "u_paper" in ps:
                pts.append((float(np.median(ps["e_rms"])), float(np.median(ps["u_paper"]))))
        pts = [p for p in pts if all(math.isfinite(v) for v in p)]
        if pts:
            xs, ys = zip(*pts)
            ax.scatter(xs, ys, s=10, alpha=0.35, color=color, label=f"{ctl}: trials")
            front = sorted(pts[i] for i in _front(pts))
            ax.plot(*zip(*front), color=color, lw=1.5, label=f"{ctl}: Pareto front")
        pv = entry.paper_on_tuning_seeds
        if len(pv) >= 2:
            ax.scatter([pv[0]], [pv[1]], marker="s", s=50, color=color, edgecolor="k", label=f"{ctl}: paper gains")
        if len(entry.values) >= 2:
            ax.scatter([entry.values[0]], [entry.values[1]], marker="*", s=150, color=color, edgecolor="k",
                       label=f"{ctl}: judged at")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"{plan.statistic} e_rms over the tuning seeds")
    ax.set_ylabel(f"{plan.statistic} u_paper over the tuning seeds")
    ax.legend(fontsize=7)
    ax.set_title("Tuning trials and Pareto fronts")
    fig.tight_layout()
    path = out / "pareto.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
