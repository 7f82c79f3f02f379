"""`lbexp report fair`: the fair comparison (lbexp tune experiment=fair_table1), from the store.

Reads the plan `STORE/tune/fair-STUDY.json` (which trial each controller is judged at), the
Optuna studies beside it (every trial, for the Pareto fronts) and the held-out runs (labels
STUDY / CONTROLLER_paper, CONTROLLER_tuned). Writes fair.md, fair.csv, paired.csv, pareto.png.
"""

import math

import numpy as np

from ..errors import UserError
from ..record.columns import REGISTRY, shown_in
from . import fmt, fmt_pct, output_dir, stale_note
from .levels import ALPHA
from .outcomes import DIVERGED, runs, scores
from .stats import beats, family_lines, family_sizes, median_ci, paired_table, pairs_note, significant, wilson

METRICS = shown_in("paper")


def metrics_of(plan):
    """The paper's columns, then any objective the study was tuned on that they lack (the composite
    comparison tunes e_rms_steady and u_rms)."""
    return METRICS + tuple(o for o in plan.objectives if o not in METRICS)
# the Holm families, declared before any data is read: a comparison's family is in its label
FAMILIES = {"tuned": "the second controller against the first, both at their tuned gains (the verdicts)",
            "paper gains": "the same two at the paper's gains",
            "tuning": "each controller at its tuned gains against itself at the paper's",
            "null baselines": "each of the two against each null baseline, all at their tuned gains"}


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
    summary, stale = store.current()
    df = summary[summary["study"] == study]
    ctls = list(plan.controllers)
    rows, frames = [], {}
    for ctl in ctls:
        for kind in ("paper", "tuned"):
            sub = df[df["variant"] == f"{ctl}_{kind}"]
            if sub.empty:
                raise UserError(f"study {study!r} has no runs of {ctl}_{kind}; run lbexp tune experiment=fair_table1",
                                "--study")
            arm = runs(sub).set_index("seed")
            frames[(ctl, kind)] = arm
            g = getattr(plan.controllers[ctl], kind)
            r = {"controller": ctl, "gains": kind, "ke": g["ke"], "ks": g["ks"], "gamma": g["gamma"],
                 "seeds": len(arm), "diverged": int((arm["status"] == DIVERGED).sum())}
            r["fail_rate"], r["fail_lo"], r["fail_hi"] = wilson(r["diverged"], r["seeds"])
            for m in metrics_of(plan):           # every seed: a diverged run is +inf (outcomes.py)
                med, lo, hi = median_ci(scores(arm, m)) if len(arm) >= 2 else (math.nan,) * 3
                r[f"{m}_median"], r[f"{m}_lo"], r[f"{m}_hi"] = med, lo, hi
            rows.append(r)
    # the first two controllers are the comparison; any further ones are null baselines both must beat
    base, other = ctls[0], ctls[1] if len(ctls) > 1 else ctls[0]
    nulls = ctls[2:]
    pairs = [({"comparison": f"{other} vs {base}, tuned gains", "family": "tuned"}, frames[(base, "tuned")],
              frames[(other, "tuned")]),
             ({"comparison": f"{other} vs {base}, paper gains", "family": "paper gains"}, frames[(base, "paper")],
              frames[(other, "paper")])]
    pairs += [({"comparison": f"{c}: tuned vs paper gains", "family": "tuning"}, frames[(c, "paper")],
               frames[(c, "tuned")]) for c in ctls]
    pairs += [({"comparison": f"{c} vs {nv}, tuned gains", "family": "null baselines"}, frames[(nv, "tuned")],
               frames[(c, "tuned")]) for c in (base, other) for nv in nulls]
    paired = paired_table(pairs, metrics_of(plan))
    out = output_dir(out_dir)
    lines = _markdown(plan, rows, paired, base, other, nulls)
    (out / "fair.md").write_text("\n".join(lines) + "\n")
    pd.DataFrame(rows).to_csv(out / "fair.csv", index=False, float_format="%.6g")
    pd.DataFrame(paired).to_csv(out / "paired.csv", index=False, float_format="%.6g")
    fig = _pareto_figure(store, plan, frames, out)
    curve = _best_so_far_figure(store, plan, out)
    return [f"wrote {out / n}" for n in ("fair.md", "fair.csv", "paired.csv")] + [f"wrote {fig}", f"wrote {curve}"] + \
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
           + f"All are judged on the held-out seeds {h0}..{h1}, which the tuning never saw, paired by seed, every "
           "seed counted (a diverged run is worse than every finished one: docs/metrics.md). Each controller's "
           "sampler has its own seed, derived from its name: "
           + ", ".join(f"{c} {e.sampler_seed}" for c, e in plan.controllers.items()) + ".", "",
           "| controller | gains | k_e | k_s | Gamma | seeds | diverged [95 % CI] | " + " | ".join(
               f"{m} median [95 % CI]" for m in metrics_of(plan)) + " |",
           "|---|---|---|---|---|---|---|" + "---|" * len(metrics_of(plan))]
    for r in rows:
        gam = " then ".join(f"{g:.4g}" for g in r["gamma"])
        out.append(f"| {r['controller']} | {r['gains']} | {r['ke']:.4g} | {r['ks']:.4g} | {gam} | {r['seeds']} | "
                   f"{r['diverged']} [{fmt(100 * r['fail_lo'], 0)}, {fmt(100 * r['fail_hi'], 0)} %] | " + " | ".join(
                       f"{fmt(r[f'{m}_median'], 3)} [{fmt(r[f'{m}_lo'], 3)}, {fmt(r[f'{m}_hi'], 3)}]" for m in metrics_of(plan))
                   + " |")
    sizes = family_sizes(paired)
    out += ["", "Paired improvements of the second named over the first: per seed the log ratio log(first / "
            "second), +inf where only the first diverged, -inf where only the second did; its Hodges-Lehmann "
            "shift as a percent (positive = the second is lower), the 95 % interval that inverts the Wilcoxon "
            f"signed-rank test (it excludes 0 exactly where p < {ALPHA:g}), p, the probability of improvement, McNemar's "
            "exact p on the divergences, Holm-corrected within each family; the survivors-only effect beside. "
            "The families, declared in lbexp/report/fair.py before any data is read:", ""]
    out += family_lines({f: w for f, w in FAMILIES.items() if f in sizes}, sizes)
    out += ["", "| comparison | metric | family | pairs | with a failure | effect % [95 % CI] | p | p (Holm) | "
            "P(improve) | McNemar p (Holm) | survivors' effect % |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in paired:
        out.append(f"| {p['comparison']} | {p['metric']} | {p['family']} | {p['n']} | {p['failures']} | "
                   f"{fmt_pct(p['effect'])} [{fmt_pct(p['lo'])}, {fmt_pct(p['hi'])}] | {fmt(p['p'], 4)} | "
                   f"{fmt(p['p_holm'], 4)} | {fmt(p['poi'], 2)} | {fmt(p['mcnemar_holm'], 4)} | "
                   f"{fmt_pct(p['surv_effect'])} |")
    out += ["", "## Verdicts: tuned against tuned", ""]
    for m in metrics_of(plan):
        p = next(q for q in paired if q["comparison"].endswith("tuned gains") and q["metric"] == m)
        if significant(p, ALPHA):
            better = other if p["effect"] > 0 else base
            verdict = f"{better} is significantly better"
        else:
            verdict = "no significant difference"
        out.append(f"- **{REGISTRY[m].quantity or m} ({m})**: {verdict}: {other} vs {base} {fmt_pct(p['effect'])} % "
                   f"[{fmt_pct(p['lo'])}, {fmt_pct(p['hi'])}], Holm-corrected p = {fmt(p['p_holm'], 4)} "
                   f"({pairs_note(p)}).")
    if nulls:
        out += ["", "## Against the null baselines, each at its own tuned k_e, k_s", ""]
        for c in (base, other):
            for m in metrics_of(plan):
                parts = []
                for nv in nulls:
                    p = next(q for q in paired if q["comparison"] == f"{c} vs {nv}, tuned gains" and q["metric"] == m)
                    parts.append(f"{beats(p, ALPHA)} {nv} ({fmt_pct(p['effect'])} % [{fmt_pct(p['lo'])}, "
                                 f"{fmt_pct(p['hi'])}], Holm p = {fmt(p['p_holm'], 4)}, {pairs_note(p)})")
                out.append(f"- **{c}, {REGISTRY[m].quantity or m} ({m})**: " + "; ".join(parts) + ".")
    bounds = _bounds(plan)
    if bounds:
        out += ["", "## Chosen trials at a search bound", ""] + bounds
    out += ["", "Figures: `pareto.png`, each controller's trials (tuning seeds) in e_rms against u_paper, its front, "
            "its paper-gain point and the trial it is judged at; `best_so_far.png`, each controller's best "
            "objective over the trials so far, by the rule it is judged by (is the budget enough?)."]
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


def best_so_far(trials, objectives, budget):
    """(trial numbers, the best objective so far): by the rule a controller is judged by
    (studies/fair.choose): one objective, its lowest; two, the lowest first objective among the
    trials whose second does not exceed `budget` (NaN until one does)."""
    xs, ys, best = [], [], math.inf
    for tr in sorted(trials, key=lambda t: t.number):
        v = tr.values
        if len(objectives) == 1 or v[1] <= budget:
            best = min(best, v[0])
        xs.append(tr.number)
        ys.append(best if math.isfinite(best) else math.nan)
    return xs, ys


def _best_so_far_figure(store, plan, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    budget = plan.budget["value"] if len(plan.objectives) > 1 else math.inf
    for (ctl, entry), color in zip(plan.controllers.items(), ("tab:blue", "tab:orange", "tab:green", "tab:red",
                                                              "tab:purple")):
        xs, ys = best_so_far(_trials(store, entry.study), plan.objectives, budget)
        ax.step(xs, ys, where="post", color=color, label=ctl)
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    rule = (f"lowest {plan.statistic} {plan.objectives[0]} with {plan.objectives[1]} <= {budget:.4g}"
            if len(plan.objectives) > 1 else f"lowest {plan.statistic} {plan.objectives[0]}")
    ax.set_ylabel(f"best so far: {rule}", fontsize=7)
    ax.legend(fontsize=7)
    ax.set_title("Is the tuning budget enough? Best objective over trials (tuning seeds)", fontsize=9)
    fig.tight_layout()
    path = out / "best_so_far.png"
    fig.savefig(path, dpi=130, metadata={"Software": None})
    plt.close(fig)
    return path
