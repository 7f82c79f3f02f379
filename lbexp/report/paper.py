"""`lbexp report paper`: Table I over seeds beside the paper's values, paired claims, Figures 2-4."""

import math

import numpy as np

from ..errors import UserError
from ..record.columns import REGISTRY, shown_in
from . import fmt as _fmt
from . import fmt_pct, output_dir, stale_note
from .levels import ALPHA, POWER
from .outcomes import DIVERGED, FINISHED, paired, runs, scores
from .power import corrected, smallest_effect
from .stats import (
    TAIL_Q,
    arm,
    beats,
    family_lines,
    family_sizes,
    mean_ci,
    paired_table,
    pairs_note,
    significant,
    wilson,
)

# Table I of the paper, one realisation each (docs/paper.md); control is lbexp's own row.
ROWS = [("dnn", "DNN"), ("control", "DNN, Gamma 100 then 40 (control)"), ("dropout", "Dropout DNN"),
        ("period_0.2", "Dropout DNN, delta_t = 0.2 s"), ("period_0.05", "Dropout DNN, delta_t = 0.05 s"),
        ("no_deactivation", "Dropout DNN, no dropout deactivation"),
        ("deactivation_1s", "Dropout DNN, dropout deactivation after 1 s"),
        ("frozen", "Frozen network, Gamma = 0 (null baseline)"), ("feedback", "Feedback alone, no network (null baseline)")]
# the null baselines each learning controller must beat (docs/findings.md, "Does the network learn?")
NULLS = ("frozen", "feedback")
CONTROLLERS = (("dnn", "DNN"), ("dropout", "Dropout DNN"))
PAPER = {"dnn": (1.32, 41.81, 780.19), "dropout": (0.81, 19.44, 386.67), "period_0.2": (0.88, 23.87, 461.83),
         "period_0.05": (0.90, 22.64, 430.79), "no_deactivation": (0.78, 20.40, 399.93),
         "deactivation_1s": (0.86, 20.00, 387.32)}
# the metrics, from the one registry (record/columns.py): the paper's three columns in its conventions;
# time-normalised effort and the off-trajectory error (generalisation); the paired table, without
# u_rms: it is u_paper times a constant of the configuration, so its paired percentages are
# u_paper's, and a second test of the same thing would only inflate the Holm correction
COLUMNS, EXTRA, PAIRED = shown_in("paper"), shown_in("extra"), shown_in("paired")
# the paper's claimed improvements of the Dropout DNN over the DNN, % (Section V)
CLAIMED = {"e_rms": 38.32, "ferr_rms": 53.67, "u_paper": 50.44}
CLAIMS = tuple((m, CLAIMED[m], REGISTRY[m].quantity) for m in COLUMNS)
# the Holm families, declared here before any data is read: a test's family follows from its
# comparison and metric alone, so a row added to the table moves no adjusted p outside its family
FAMILIES = {
    "headline": "the paper's headline claims: the Dropout DNN against the DNN on e_rms, ferr_rms and u_paper, "
                "and McNemar's test of their divergences",
    "ablation": "the ablation rows (every other row of Table I) against the DNN on the same three metrics, and "
                "McNemar's test of each row's divergences",
    "null baselines": "the DNN and the Dropout DNN against each null baseline (frozen network, feedback alone) on "
                      "the three metrics and offtraj_rms, and McNemar's test of each pair of arms",
    "generalisation": "offtraj_rms (the error off the trajectory) of the Dropout DNN and of each ablation row "
                      "against the DNN",
}


def family(label, metric):
    """The family of a comparison's test of `metric` (None: its McNemar test); FAMILIES says what each holds."""
    if "null" in label:
        return "null baselines"
    if metric == "offtraj_rms":
        return "generalisation"
    return "headline" if label["variant"] == "dropout" else "ablation"


def tables(df, with_nulls=True):
    """(table rows, paired rows, verdicts, null rows) as lists of dicts from a summary DataFrame of one
    study. Table rows carry each metric's mean [CI] and median over the finished seeds (the paper's
    kind of number), and over every seed (outcomes.py) the failure rate with its Wilson interval, the
    IQM [CI] and the tail figure; paired rows (each row against the DNN, and each controller against
    each null baseline) and verdicts count every seed where both arms ran."""
    out = runs(df)
    ok = out[out["status"] == FINISHED]
    rows = []
    for var, label in (ROWS if with_nulls else [r for r in ROWS if r[0] not in NULLS]):
        sub = out[out["variant"] == var]
        fin = ok[ok["variant"] == var]
        r = {"variant": var, "label": label, "seeds": len(sub), "diverged": int((sub["status"] == DIVERGED).sum())}
        r["fail_rate"], r["fail_lo"], r["fail_hi"] = wilson(r["diverged"], r["seeds"])
        for m in COLUMNS + EXTRA:
            mean, lo, hi = mean_ci(fin[m])
            r[f"{m}_paper"] = PAPER.get(var, (math.nan,) * 3)[COLUMNS.index(m)] if m in COLUMNS else math.nan
            r[f"{m}_mean"], r[f"{m}_lo"], r[f"{m}_hi"] = mean, lo, hi
            r[f"{m}_median"] = float(np.median(fin[m])) if len(fin) else math.nan
            if m in COLUMNS:        # the every-seed table shows the paper's three columns
                every = arm(scores(sub, m))
                r.update({f"{m}_{k}": every[k] for k in ("iqm", "iqm_lo", "iqm_hi", "p90")})
        rows.append(r)
    side = {v: out[out["variant"] == v].set_index("seed") for v in set(out["variant"])}
    base = side.get("dnn", out.iloc[:0].set_index("seed"))
    paired = paired_table([({"base": "dnn", "variant": var, "label": label}, base, side[var])
                           for var, label in ROWS[1:] if var not in NULLS], PAIRED, family=family)
    nulls = null_rows(out) if with_nulls else []
    sizes = family_sizes(paired + nulls)
    other = side["dropout"]
    verdicts = []
    for m, claimed, what in CLAIMS:
        imp = next(p for p in paired if p["variant"] == "dropout" and p["metric"] == m)
        inside = not math.isnan(imp["lo"]) and imp["lo"] <= claimed <= imp["hi"]
        # the smallest effect at the level Holm's first step gives one test of the claims' family
        alpha = corrected(ALPHA, max(1, sizes[imp["family"]]))
        verdicts.append({"metric": m, "what": what, "claimed": claimed, **imp,
                         "significant": significant(imp, ALPHA) and imp["effect"] > 0, "inside": inside,
                         "alpha_test": alpha, "detectable": _detectable(base, other, m, alpha)})
    return rows, paired, verdicts, nulls


def _detectable(base, other, metric, alpha):
    """The smallest improvement the pairs' own seeds detect with power levels.POWER at alpha (report/power.py)."""
    r, fixed = paired(base, other, metric)
    if len(r) < 2 or np.isnan(r).any():
        return math.nan
    return smallest_effect(r, fixed, len(r), alpha, POWER)


def null_rows(df):
    """The null baselines family: each controller against each null baseline of the same seed, on the
    paired table's metrics (the paper's columns and the error off the trajectory), every seed counted."""
    out = runs(df)
    side = {v: out[out["variant"] == v].set_index("seed") for v in NULLS + tuple(c for c, _ in CONTROLLERS)}
    return paired_table([({"base": nv, "variant": c, "label": f"{cl} against {nv}", "null": nv}, side[nv], side[c])
                         for c, cl in CONTROLLERS for nv in NULLS], list(PAIRED), family=family)


def null_sentences(rows):
    """Per claim metric, for the DNN and the Dropout DNN: do they beat each null baseline? (rows: the
    null baselines family of `tables`.)"""
    out = []
    for m, _, what in CLAIMS:          # one line per claim
        parts = []
        for c, cl in CONTROLLERS:
            said = []
            for nv in NULLS:
                r = next(x for x in rows if x["variant"] == c and x["null"] == nv and x["metric"] == m)
                said.append(f"{beats(r, ALPHA)} {nv} ({_fmt(r['effect'], 1)} % [{_fmt(r['lo'], 1)}, "
                            f"{_fmt(r['hi'], 1)}], Holm p {_fmt(r['p_holm'], 4)}, {pairs_note(r)})")
            parts.append(f"the {cl} " + " and ".join(said))
        out.append(f"{what} (`{m}`): " + "; ".join(parts) + ".")
    return out


PAIRED_NOTE = ("Over every seed where both arms ran, per seed the log ratio log(base / row) (+inf where only the "
               "base diverged, -inf where only the row did, 0 where both did: docs/metrics.md, \"Paired "
               "comparisons\"). The effect is its Hodges-Lehmann shift, shown as the percent improvement "
               "100 (1 - base/row ratio) it means; the 95 % interval inverts the Wilcoxon signed-rank test whose p "
               f"is beside, so the interval excludes 0 exactly where p < {ALPHA:g}. Beside them: the share of seeds that "
               "improve, the probability of improvement P(row better on the same seed, ties half) with its "
               "bootstrap 95 % CI, and McNemar's exact p on which arm diverged. Holm's correction runs within each "
               "family; the survivors only (the seeds where both finished) are beside, labelled, Holm within their "
               "own family.")


def _markdown(rows, paired, verdicts, study, nulls=()):
    sizes = family_sizes(paired + list(nulls))
    out = [f"# Table I over seeds (study `{study}`)", "",
           "Each cell: paper (one realisation) | lbexp mean [95 % CI] (median) over finished seeds. "
           "`u_paper` is the paper's control-effort convention on its 0.01 s grid; `u_rms` is time-normalised.", "",
           "`offtraj_rms`: ||f - Phi(x, I, theta_hat(T))|| off the trajectory, the generalisation dropout is meant to improve.",
           "", "Holm families (declared in lbexp/report/paper.py before any data is read; Holm's correction runs "
           "within each, never across):", "", *family_lines(FAMILIES, sizes), "",
           "| row | seeds | diverged | e_rms: paper | lbexp | ferr_rms: paper | lbexp | u_paper: paper | lbexp | u_rms lbexp "
           "| offtraj_rms lbexp |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = []
        for m in COLUMNS:
            cells += [_fmt(r[f"{m}_paper"]), f"{_fmt(r[f'{m}_mean'])} [{_fmt(r[f'{m}_lo'])}, {_fmt(r[f'{m}_hi'])}] ({_fmt(r[f'{m}_median'])})"]
        note = "" if r["seeds"] - r["diverged"] else " (none finished)"
        extra = " | ".join(f"{_fmt(r[f'{m}_mean'])} [{_fmt(r[f'{m}_lo'])}, {_fmt(r[f'{m}_hi'])}]" for m in EXTRA)
        out.append(f"| {r['label']}{note} | {r['seeds']} | {r['diverged']} | " + " | ".join(cells) + f" | {extra} |")
    out += ["", "## Every seed counted", "",
            "A diverged run counts as worse than every finished one (docs/metrics.md, \"Outcomes\"): the failure rate "
            "with its Wilson 95 % interval; per metric the interquartile mean (IQM, the mean of the middle half of the "
            f"seeds) with a bootstrap 95 % CI, and the {int(100 * TAIL_Q)}th percentile over seeds (p90; inf where more "
            "than a tenth of the seeds diverged). Figure `profiles.png`: each row's performance profile.", "",
            "| row | seeds | failure rate [95 % CI] | " + " | ".join(f"{m} IQM [95 % CI] | {m} p90" for m in COLUMNS) + " |",
            "|---|---|---|" + "---|---|" * len(COLUMNS)]
    for r in rows:
        cells = [f"{_fmt(r[f'{m}_iqm'])} [{_fmt(r[f'{m}_iqm_lo'])}, {_fmt(r[f'{m}_iqm_hi'])}] | {_fmt(r[f'{m}_p90'])}"
                 for m in COLUMNS]
        out.append(f"| {r['label']} | {r['seeds']} | {_fmt(100 * r['fail_rate'], 0)} % [{_fmt(100 * r['fail_lo'], 0)}, "
                   f"{_fmt(100 * r['fail_hi'], 0)}] | " + " | ".join(cells) + " |")
    out += ["", "## Paired improvement over the DNN row (same seed)", "", PAIRED_NOTE + " `u_rms` is left out: it "
            "is `u_paper` times a constant, so its ratios are the same.", "",
            "| row | metric | family | pairs | with a failure | effect % | 95 % CI | p | p (Holm) | improves | "
            "P(improve) [95 % CI] | McNemar p (Holm) | survivors: pairs | effect % [95 % CI] | p (Holm) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in paired:
        out.append(f"| {p['label']} | {p['metric']} | {p['family']} | {p['n']} | {p['failures']} | "
                   f"{fmt_pct(p['effect'])} | [{fmt_pct(p['lo'])}, {fmt_pct(p['hi'])}] | {_fmt(p['p'], 4)} | "
                   f"{_fmt(p['p_holm'], 4)} | {_fmt(100 * p['share'], 0)} % | {_fmt(p['poi'], 2)} "
                   f"[{_fmt(p['poi_lo'], 2)}, {_fmt(p['poi_hi'], 2)}] | {_fmt(p['mcnemar_holm'], 4)} | {p['surv_n']} | "
                   f"{fmt_pct(p['surv_effect'])} [{fmt_pct(p['surv_lo'])}, {fmt_pct(p['surv_hi'])}] | "
                   f"{_fmt(p['surv_p_holm'], 4)} |")
    out += ["", "## The paper's headline claims (Dropout DNN vs DNN)", ""]
    out += [f"- {line}" for line in verdict_sentences(verdicts)]
    if nulls:
        out += ["", "## Against the null baselines (does the network learn?)", "",
                "Paired improvement of each controller over each baseline of the same seed, as above (the baseline is "
                f"the base), every seed counted, Holm within the null baselines family (alpha {ALPHA:g}).", ""]
        out += [f"- {line}" for line in null_sentences(nulls)]
    return "\n".join(out) + "\n"


def verdict_sentences(verdicts):
    """One sentence per headline claim: does it hold, where does the paper's figure lie, what could these
    seeds detect at the family's corrected level."""
    out = []
    for v in verdicts:
        holds = "holds" if v["significant"] else "does not hold"
        where = "inside" if v["inside"] else "outside"
        out.append(f"{v['claimed']:.2f} % lower {v['what']} (`{v['metric']}`): a significant improvement {holds} "
                   f"here (effect {fmt_pct(v['effect'])} %, 95 % CI [{fmt_pct(v['lo'])}, {fmt_pct(v['hi'])}], "
                   f"p = {_fmt(v['p'], 4)}, Holm-corrected within the {v['family']} family of {v['family_size']} "
                   f"{_fmt(v['p_holm'], 4)}, {pairs_note(v)}; P(improve) {_fmt(v['poi'], 2)}); the paper's "
                   f"{v['claimed']:.2f} % lies {where} the interval. These {v['n']} seeds detect an improvement of "
                   f"{_fmt(v['detectable'], 1)} % or more with {int(100 * POWER)} % power at alpha "
                   f"{_fmt(v['alpha_test'], 4)} ({ALPHA:g} over the family's {v['family_size']} tests, Holm's first step; "
                   "`lbexp power --family-size`).")
    return out


def _tex(rows):
    out = [r"\begin{tabular}{lrr" + "ll" * len(COLUMNS) + "}", r"\toprule",
           r"Row & Seeds & Div. & " + " & ".join(r"\multicolumn{2}{c}{" + m.replace("_", "\\_") + "}" for m in COLUMNS)
           + r" \\", r" & & & " + " & ".join(["Paper & lbexp mean [95\\% CI]"] * len(COLUMNS)) + r" \\", r"\midrule"]
    for r in rows:
        cells = []
        for m in COLUMNS:
            cells += [_fmt(r[f"{m}_paper"]), f"{_fmt(r[f'{m}_mean'])} [{_fmt(r[f'{m}_lo'])}, {_fmt(r[f'{m}_hi'])}]"]
        label = r["label"].replace("_", "\\_")
        out.append(f"{label} & {r['seeds']} & {r['diverged']} & " + " & ".join(cells) + r" \\")
    out += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(out) + "\n"


def _one_run_per_seed(df, study):
    """Each row of Table I is a distribution over seeds, paired by seed: a variant holding two runs
    of one seed (a study swept over another key too) has no single value per seed."""
    from ..record.columns import config_columns
    dup = df[df.duplicated(["variant", "seed"], keep=False)]
    if dup.empty:
        return
    var = dup["variant"].iloc[0]
    sub = dup[dup["variant"] == var]
    keys = [k for k, _ in config_columns() if k != "seed" and sub[k].nunique(dropna=False) > 1]
    raise UserError(f"study {study!r} has {len(sub)} runs of variant {var!r} with seed {sub['seed'].iloc[0]} "
                    f"(they differ in {', '.join(keys) or 'their input files'}); a Table I row needs one run per seed: "
                    "run the others in a study of their own (--study)", "--study")


def write_paper_report(store, study, out_dir):
    import pandas as pd

    from .figures import paper_figures
    from .html import write_html
    summary, stale = store.current()
    df = summary[summary["study"] == study]
    required = [v for v, _ in ROWS if v not in NULLS]       # a store from before the null baselines still reports
    missing = [v for v in required if v not in set(df["variant"])]
    if missing:
        what = f"lacks rows {', '.join(missing)}" if len(df) else "has no runs"
        raise UserError(f"study {study!r} {what}; run: lbexp run --multirun experiment=paper_table1 "
                        f"'seed=range(0,N)'" + (f" --study {study}" if study != "paper_table1" else ""), "--study")
    _one_run_per_seed(df, study)
    out = output_dir(out_dir)
    has_nulls = all(v in set(df["variant"]) for v in NULLS)
    rows, paired, verdicts, nulls = tables(df, has_nulls)
    (out / "table1.md").write_text(_markdown(rows, paired, verdicts, study, nulls))
    pd.DataFrame(rows).to_csv(out / "table1.csv", index=False, float_format="%.6g")
    pd.DataFrame(paired + nulls).to_csv(out / "paired.csv", index=False, float_format="%.6g")
    (out / "table1.tex").write_text(_tex(rows))
    figs = paper_figures(store, df, out)
    from .figures import layer_figure, profile_figure
    heat = layer_figure(store, df, out, ("dnn", "dropout"))
    prof = profile_figure(df, out, [v for v, _ in ROWS if v in set(df["variant"])], COLUMNS)
    figs = figs + heat + prof
    sizes = family_sizes(paired + nulls)
    text = {"families": family_lines(FAMILIES, sizes), "verdicts": verdict_sentences(verdicts),
            "nulls": null_sentences(nulls) if nulls else [], "paired_note": PAIRED_NOTE}
    page = write_html(store, df, out, study, rows, paired, text, figs, COLUMNS, EXTRA)
    return [f"wrote {out / n}" for n in ("table1.md", "table1.csv", "paired.csv", "table1.tex")] + \
        [f"wrote {f}" for f in figs] + [f"wrote {out / 'seeds.png'}", f"wrote {page}"] + stale_note(stale)
