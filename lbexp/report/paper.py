"""`lbexp report paper`: Table I over seeds beside the paper's values, paired claims, Figures 2-4."""

import math

import numpy as np

from ..errors import UserError
from ..record.columns import REGISTRY, shown_in
from . import fmt as _fmt
from . import fmt_pct, output_dir, stale_note
from .outcomes import DIVERGED, FINISHED, paired, runs, scores
from .power import smallest_effect
from .stats import TAIL_Q, arm, beats, mean_ci, paired_table, pairs_note, wilson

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
ALPHA = 0.05
POWER = 0.8          # the power at which report paper states the smallest effect its seeds detect


def tables(df, with_nulls=True):
    """(table rows, paired rows, verdicts) as lists of dicts from a summary DataFrame of one study.
    Table rows carry each metric's mean [CI] and median over the finished seeds (the paper's kind of
    number), and over every seed (outcomes.py) the failure rate with its Wilson interval, the IQM
    [CI] and the tail figure; paired rows and verdicts count every seed where both arms ran."""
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
    base = out[out["variant"] == "dnn"].set_index("seed")
    paired = paired_table([({"variant": var, "label": label}, base, out[out["variant"] == var].set_index("seed"))
                           for var, label in ROWS[1:] if with_nulls or var not in NULLS], PAIRED)
    other = out[out["variant"] == "dropout"].set_index("seed")
    verdicts = []
    for m, claimed, what in CLAIMS:
        imp = next(p for p in paired if p["variant"] == "dropout" and p["metric"] == m)
        # significant after Holm's correction across the whole paired table, every seed counted
        sig = imp["n"] >= 2 and not math.isnan(imp["p_holm"]) and imp["p_holm"] < ALPHA and imp["median"] > 0
        inside = not math.isnan(imp["lo"]) and imp["lo"] <= claimed <= imp["hi"]
        verdicts.append({"metric": m, "what": what, "claimed": claimed, **imp, "significant": sig, "inside": inside,
                         "detectable": _detectable(base, other, m)})
    return rows, paired, verdicts


def _detectable(base, other, metric):
    """The smallest improvement the pairs' own seeds detect with 80 % power at alpha (report/power.py)."""
    pct, fixed = paired(base, other, metric)
    if len(pct) < 2 or np.isnan(pct).any():
        return math.nan
    return smallest_effect(pct, fixed, len(pct), ALPHA, POWER)


def null_verdicts(df):
    """Per claim metric, for the DNN and the Dropout DNN: do they beat each null baseline? The paired
    improvement of the controller over the baseline (100 (null - controller) / null), every seed
    counted, Holm across these tests."""
    out = runs(df)
    side = {v: out[out["variant"] == v].set_index("seed") for v in NULLS + tuple(c for c, _ in CONTROLLERS)}
    pairs = [({"controller": c, "clabel": cl, "null": nv}, side[nv], side[c]) for c, cl in CONTROLLERS for nv in NULLS]
    rows = paired_table(pairs, list(COLUMNS))
    out = []
    for m, _, what in CLAIMS:          # one line per claim
        parts = []
        for c, cl in CONTROLLERS:
            said = []
            for nv in NULLS:
                r = next(x for x in rows if x["controller"] == c and x["null"] == nv and x["metric"] == m)
                said.append(f"{beats(r, ALPHA)} {nv} ({_fmt(r['median'], 1)} %, Holm p {_fmt(r['p_holm'], 4)}, "
                            f"{pairs_note(r)})")
            parts.append(f"the {cl} " + " and ".join(said))
        out.append(f"{what} (`{m}`): " + "; ".join(parts) + ".")
    return rows, out


def _markdown(rows, paired, verdicts, study, nulls=()):
    out = [f"# Table I over seeds (study `{study}`)", "",
           "Each cell: paper (one realisation) | lbexp mean [95 % CI] (median) over finished seeds. "
           "`u_paper` is the paper's control-effort convention on its 0.01 s grid; `u_rms` is time-normalised.", "",
           "`offtraj_rms`: ||f - Phi(x, I, theta_hat(T))|| off the trajectory, the generalisation dropout is meant to improve.",
           "",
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
    out += ["", "## Paired improvement over the DNN row (same seed)", "",
            "Over every seed where both rows ran: the median of 100 (DNN - row) / DNN (+100 % where only the DNN "
            "diverged, -inf where only the row did, 0 where both did), its bootstrap 95 % CI, the Wilcoxon "
            "signed-rank p, the share of seeds that improve and the probability of improvement P(row better on the "
            "same seed, ties half) with its bootstrap 95 % CI; McNemar's exact p on which arm diverged. Holm's "
            "correction covers the signed-rank and McNemar tests of this table together. Beside them, labelled, the "
            "survivors only (the seeds where both finished, Holm within their own family). `u_rms` is left out: it "
            "is `u_paper` times a constant, so its percentages are the same.", "",
            "| row | metric | pairs | with a failure | median % | 95 % CI | p | p (Holm) | improves | P(improve) "
            "[95 % CI] | McNemar p (Holm) | survivors: pairs | median % [95 % CI] | p (Holm) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in paired:
        out.append(f"| {p['label']} | {p['metric']} | {p['n']} | {p['failures']} | {fmt_pct(p['median'])} | "
                   f"[{fmt_pct(p['lo'])}, {fmt_pct(p['hi'])}] | {_fmt(p['p'], 4)} | {_fmt(p['p_holm'], 4)} | "
                   f"{_fmt(100 * p['share'], 0)} % | {_fmt(p['poi'], 2)} [{_fmt(p['poi_lo'], 2)}, {_fmt(p['poi_hi'], 2)}] | "
                   f"{_fmt(p['mcnemar_holm'], 4)} | {p['surv_n']} | {fmt_pct(p['surv_median'])} "
                   f"[{fmt_pct(p['surv_lo'])}, {fmt_pct(p['surv_hi'])}] | {_fmt(p['surv_p_holm'], 4)} |")
    out += ["", "## The paper's headline claims (Dropout DNN vs DNN)", ""]
    for v in verdicts:
        holds = "holds" if v["significant"] else "does not hold"
        where = "inside" if v["inside"] else "outside"
        out.append(f"- {v['claimed']:.2f} % lower {v['what']} (`{v['metric']}`): a significant improvement "
                   f"{holds} here (median {fmt_pct(v['median'])} %, 95 % CI [{fmt_pct(v['lo'])}, {fmt_pct(v['hi'])}], "
                   f"p = {_fmt(v['p'], 4)}, Holm-corrected {_fmt(v['p_holm'], 4)}, {pairs_note(v)}; P(improve) "
                   f"{_fmt(v['poi'], 2)}); the paper's {v['claimed']:.2f} % lies {where} the interval. These "
                   f"{v['n']} seeds detect an improvement of {_fmt(v['detectable'], 1)} % or more with "
                   f"{int(100 * POWER)} % power (`lbexp power`).")
    if nulls:
        out += ["", "## Against the null baselines (does the network learn?)", "",
                "Paired improvement of each controller over each baseline of the same seed, 100 (baseline - "
                "controller) / baseline, every seed counted, Holm-corrected across these tests (alpha 0.05).", ""]
        out += [f"- {line}" for line in nulls]
    return "\n".join(out) + "\n"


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
    rows, paired, verdicts = tables(df, has_nulls)
    nulls = null_verdicts(df)[1] if has_nulls else []
    (out / "table1.md").write_text(_markdown(rows, paired, verdicts, study, nulls))
    pd.DataFrame(rows).to_csv(out / "table1.csv", index=False, float_format="%.6g")
    pd.DataFrame(paired).to_csv(out / "paired.csv", index=False, float_format="%.6g")
    (out / "table1.tex").write_text(_tex(rows))
    figs = paper_figures(store, df, out)
    from .figures import layer_figure, profile_figure
    heat = layer_figure(store, df, out, ("dnn", "dropout"))
    prof = profile_figure(df, out, [v for v, _ in ROWS if v in set(df["variant"])], COLUMNS)
    figs = figs + heat + prof
    page = write_html(store, df, out, study, rows, paired, verdicts, figs, COLUMNS, EXTRA, nulls)
    return [f"wrote {out / n}" for n in ("table1.md", "table1.csv", "paired.csv", "table1.tex")] + \
        [f"wrote {f}" for f in figs] + [f"wrote {out / 'seeds.png'}", f"wrote {page}"] + stale_note(stale)
