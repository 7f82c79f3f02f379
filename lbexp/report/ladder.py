"""`lbexp report ladder`: the attribution ladder, from the authors' code to lbexp's defaults.

experiment=authors_ladder runs, for each rung, a DNN arm and a Dropout DNN arm (variants
ladder_rN_dnn, ladder_rN_dropout), each rung one change away from the rung before (RUNGS says
which; docs/authors-code.md says why in this order). Per rung and metric: the paired
improvement of the Dropout DNN over the DNN by the reports' one procedure (report/signed_rank.py:
the Hodges-Lehmann shift of log(DNN / Dropout DNN) per seed as a percent, the interval that inverts
its signed-rank test, p), the probability of improvement, McNemar's test of the divergences, and
Holm's adjustment within one family declared here, the whole ladder (FAMILY); over every seed where
both arms ran (a divergence counts as the worst outcome: report/outcomes.py), with the
survivors-only effect beside; and, with --select N, the improvement a best-of-N protocol
would report: each arm keeps, in each block of N consecutive seeds, the run of lowest
e_rms^2 + 0.01 u_rms^2 (the cost the authors' Comparison.m computes, lines 38-39), and the
median over blocks of the improvement between the two kept runs is `select_pct`. No new runs.
"""

import math
import re

import numpy as np

from ..errors import UserError
from . import fmt, fmt_pct, output_dir, stale_note
from .figures import error_bars
from .levels import ALPHA
from .outcomes import DIVERGED, improvement, median, runs, scores
from .paper import CLAIMS
from .stats import paired_table, pairs_note

METRICS = tuple(m for m, _, _ in CLAIMS)          # the paper's columns (shown_in("paper"))
ARMS = ("dnn", "dropout")
SELECT_COST_U = 0.01                                 # Comparison.m: cost = e_rms^2 + 0.01 u_rms^2
# the one Holm family, declared before any data is read: every rung's signed-rank tests and McNemar tests
FAMILY = "ladder"


# The rungs (variants ladder_rN_dnn and ladder_rN_dropout of experiment=authors_ladder), each one change
# from the rung before: what it changes, as the report captions it (docs/authors-code.md says why in this order).
RUNGS = {
    0: "the authors' code as it is (authors_dnn, authors_dropout)",
    1: "x_d5's derivative with its chain-rule factor cos t",
    2: "phi' taken at each layer's pre-activation",
    3: 'each mask held for its whole period (dropout.policy=random), not one step then zeros',
    4: "the dropout arm's Gamma after 2 s: 40, as the paper says (the code has 20)",
    5: 'classical RK4 at dt = 1e-3 s instead of forward Euler at 1e-2 s',
    6: "the paper's gains k_e = 10.5, k_s = 1.5",
    7: "the paper's delta_t = 0.1 s, and 5 of 10 neurons kept (lbexp's default where the paper is silent)",
    8: "the paper's plant (n = 3, x(0) = [5, 1, -5]), 7 hidden layers with a bias input, N(0, 10) weights",
    9: "RK4's step dt = 1e-4 s, lbexp's default",
    10: "the ball projection, margin 2: lbexp's defaults (variant=dnn, variant=dropout)",
    11: "beyond the defaults: the dropout arm keeps the DNN's Gamma = 100 throughout, so the arms differ in dropout alone",
}


def rungs():
    """[(rung number, what it changes)], in order."""
    return sorted(RUNGS.items())


def variant(n, arm):
    return f"ladder_r{n}_{arm}"


def kept_run(side):
    """The run a best-of-N protocol keeps of `side` (rows with status and the metrics): its lowest
    e_rms^2 + 0.01 u_rms^2, a diverged run's cost +inf (kept only where every run diverged)."""
    cost = scores(side, "e_rms") ** 2 + SELECT_COST_U * scores(side, "u_rms") ** 2
    return side.iloc[[int(np.argmin(cost))]]


def select_improvement(base, other, N, metrics=METRICS):
    """Median over blocks of N consecutive seeds of the improvement (outcomes.improvement) between the
    runs each arm keeps: its lowest e_rms^2 + 0.01 u_rms^2 in the block, a diverged run's cost +inf
    (kept only where the whole block diverged); per metric. base, other: frames (status and metrics)
    indexed by seed. Only whole blocks count (a last partial block is left out); NaN where there is none."""
    seeds = sorted(set(base.index) | set(other.index))
    out = {m: [] for m in metrics}
    for b0 in range(0, len(seeds) - N + 1, N):
        block = seeds[b0:b0 + N]
        kept = []
        for side in (base, other):
            sub = side.loc[[s for s in block if s in side.index]]
            if sub.empty:
                break
            kept.append(kept_run(sub))
        if len(kept) < 2:
            continue
        for m in metrics:
            out[m].append(improvement(scores(kept[0], m), scores(kept[1], m))[0])
    return {m: (median(v) if v else math.nan, len(v)) for m, v in out.items()}


def tables(df, select=None):
    """(rows, counts): one row per rung and metric (rung, change, metric, n, effect_pct, ci_low, ci_high,
    p, p_holm, share, and select_pct / select_blocks with --select); counts: runs and diverged per rung and arm."""
    ladder = rungs()
    pairs, counts = [], []
    for n, change in ladder:
        sides = []
        for arm in ARMS:
            sub = df[df["variant"] == variant(n, arm)]
            counts.append({"rung": n, "arm": arm, "runs": len(sub), "diverged": int((sub["status"] == DIVERGED).sum())})
            sides.append(runs(sub).set_index("seed"))
        pairs.append(({"rung": n, "change": change}, sides[0], sides[1]))
    rows = paired_table(pairs, list(METRICS), family=lambda label, metric: FAMILY)
    out = []
    for r in rows:
        out.append({"rung": r["rung"], "change": r["change"], "metric": r["metric"], "n": r["n"],
                    "failures": r["failures"], "effect_pct": r["effect"], "ci_low": r["lo"], "ci_high": r["hi"],
                    "p": r["p"], "p_holm": r["p_holm"], "share": r["share"], "poi": r["poi"], "mcnemar_p": r["mcnemar_p"],
                    "mcnemar_holm": r["mcnemar_holm"], "family_size": r["family_size"], "surv_n": r["surv_n"], "surv_effect_pct": r["surv_effect"],
                    "surv_p_holm": r["surv_p_holm"]})
    if select:
        for (label, base, other) in pairs:
            sel = select_improvement(base, other, select)
            for r in out:
                if r["rung"] == label["rung"]:
                    r["select_pct"], r["select_blocks"] = sel[r["metric"]]
    return out, counts


def sentences(rows, contexts=None):
    """One sentence per rung: its pairs, how the paired improvement (the effect) moved against the rung
    before, as points and as a share of the paper's claim, per metric; and `contexts` (rung -> text,
    from the factorial: report/factorial.py) where the rung's change is a factor there."""
    contexts = contexts or {}
    claim = {m: c for m, c, _ in CLAIMS}
    by = {}
    for r in rows:
        by.setdefault(r["rung"], {})[r["metric"]] = r
    out, prev = [], None
    for n in sorted(by):
        cur = by[n]
        change = cur[METRICS[0]]["change"]
        if prev is None:
            parts = [f"`{m}` {fmt_pct(cur[m]['effect_pct'])} % (paper {claim[m]:.2f} %)" for m in METRICS]
            out.append(f"Rung {n} ({change}; {pairs_note(cur[METRICS[0]])}): the Dropout DNN improves on the DNN "
                       "by " + ", ".join(parts) + "." + contexts.get(n, ""))
        else:
            parts = []
            for m in METRICS:
                a, b = prev[m]["effect_pct"], cur[m]["effect_pct"]
                d = b - a if math.isfinite(a) and math.isfinite(b) else math.nan
                share = "n/a" if math.isnan(d) else f"{100 * d / claim[m]:+.0f} % of the claimed {claim[m]:.2f} %"
                parts.append(f"`{m}` {fmt_pct(a)} -> {fmt_pct(b)} % ({'n/a' if math.isnan(d) else f'{d:+.1f}'} "
                             f"points, {share})")
            out.append(f"Rung {n} ({change}; {pairs_note(cur[METRICS[0]])}): " + "; ".join(parts) + "."
                       + contexts.get(n, ""))
        prev = cur
    return out


def _markdown(rows, counts, study, select, contexts=None):
    out = [f"# The attribution ladder (study `{study}`)", "",
           "From the authors' code as it runs (rung 0) to lbexp's defaults (rung 10), one change per rung; rung 11 "
           "goes one step beyond. Per rung: the paired improvement of the Dropout DNN over the DNN, per seed the log "
           "ratio log(DNN / Dropout DNN) over every seed where both arms ran (+inf where only the DNN diverged, "
           "-inf where only the Dropout DNN did, 0 where both did): its Hodges-Lehmann shift as a percent, the 95 % "
           f"interval that inverts the Wilcoxon signed-rank test (it excludes 0 exactly where p < {ALPHA:g}), p, p after "
           "Holm's correction, the probability of improvement P(Dropout DNN better on the same seed); McNemar's "
           "exact p (Holm) on which arm diverged; and, labelled, the effect over the survivors (the seeds where "
           "both arms finished).", "",
           f"Holm family (declared in lbexp/report/ladder.py before any data is read): **{FAMILY}**, every rung's "
           f"signed-rank and McNemar tests together ({rows[0]['family_size'] if rows else 0} tests).", ""]
    if select:
        out += [f"`select %`: the improvement a best-of-{select} protocol reports (each arm keeps the lowest "
                "e_rms^2 + 0.01 u_rms^2 in each block of "
                f"{select} consecutive seeds, as the authors' Comparison.m computes its cost; median over blocks).", ""]
    head = ("| rung | change | metric | pairs | with a failure | effect % | 95 % CI | p | p (Holm) | P(improve) | "
            "McNemar p (Holm) | survivors | survivors' effect % |" + (" select % |" if select else ""))
    out += [head, "|---|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if select else "")]
    for r in rows:
        line = (f"| {r['rung']} | {r['change']} | {r['metric']} | {r['n']} | {r['failures']} | "
                f"{fmt_pct(r['effect_pct'])} | [{fmt_pct(r['ci_low'])}, {fmt_pct(r['ci_high'])}] | {fmt(r['p'], 4)} | "
                f"{fmt(r['p_holm'], 4)} | {fmt(r['poi'], 2)} | {fmt(r['mcnemar_holm'], 4)} | {r['surv_n']} | "
                f"{fmt_pct(r['surv_effect_pct'])} |")
        if select:
            line += f" {fmt_pct(r['select_pct'])} |"
        out.append(line)
    out += ["", "## Runs", "", "| rung | DNN runs | DNN diverged | Dropout DNN runs | Dropout DNN diverged |",
            "|---|---|---|---|---|"]
    by = {(c["rung"], c["arm"]): c for c in counts}
    for n in sorted({c["rung"] for c in counts}):
        d, r = by[(n, "dnn")], by[(n, "dropout")]
        out.append(f"| {n} | {d['runs']} | {d['diverged']} | {r['runs']} | {r['diverged']} |")
    out += ["", "## Rung by rung", ""] + [f"- {s}" for s in sentences(rows, contexts)]
    return "\n".join(out) + "\n"


def _figure(rows, path, select):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(METRICS), figsize=(11, 3.6), sharex=True, constrained_layout=True)
    for ax, (m, claimed, what) in zip(axes, CLAIMS):
        sub = sorted((r for r in rows if r["metric"] == m), key=lambda r: r["rung"])
        x = np.array([r["rung"] for r in sub])
        y = np.array([r["effect_pct"] for r in sub])
        lo = np.array([r["ci_low"] for r in sub])
        hi = np.array([r["ci_high"] for r in sub])
        fin = np.isfinite(y)            # an effect of -inf (the Dropout DNN's divergences dominate) has no point
        y = np.where(fin, y, np.nan)
        err = error_bars(y, lo, hi)
        ax.errorbar(x, y, yerr=err, fmt="o-", color="tab:blue", capsize=3, label="every seed: effect, 95 % CI")
        ax.plot(x, [r["surv_effect_pct"] for r in sub], "x", color="0.4", label="survivors only: effect")
        for xi in x[~fin]:
            ax.annotate("-inf", (xi, 0.0), fontsize=6, color="tab:blue", ha="center")
        if select:
            ax.plot(x, [r["select_pct"] for r in sub], "s", color="tab:orange", mfc="none", label=f"best of {select}")
        ax.axhline(claimed, color="tab:red", ls="--", lw=1, label=f"paper's claim {claimed:.2f} %")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_title(f"{what} ({m})", fontsize=9)
        ax.set_xlabel("rung")
        ax.set_xticks(x)
    axes[0].set_ylabel("Dropout DNN improvement over DNN, %")
    axes[0].legend(fontsize=7, loc="best")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_ladder_report(store, study, out_dir, select=None, factorial=None):
    import pandas as pd
    if select is not None and select < 1:
        raise UserError(f"must be >= 1, got {select}", "--select")
    summary, stale = store.current()
    contexts = {}
    if factorial and factorial in set(summary["study"]):
        from . import factorial as fac
        contexts = fac.context_sentences(fac.tables(fac.study_runs(store, factorial)[0])[0])
    df = summary[summary["study"] == study]
    want = {variant(n, a) for n, _ in rungs() for a in ARMS}
    missing = sorted(want - set(df["variant"]), key=lambda v: (int(re.search(r"\d+", v).group()), v))
    if missing:
        what = f"lacks variants {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}" if len(df) else "has no runs"
        raise UserError(f"study {study!r} {what}; run: lbexp run --multirun experiment=authors_ladder 'seed=range(0,N)'"
                        + (f" --study {study}" if study != "authors_ladder" else ""), "--study")
    if select is not None:
        fewest = int(df[df["variant"].isin(want)].groupby("variant")["seed"].nunique().min())
        if select > fewest:
            raise UserError(f"must be at most the seeds of the ladder's arms ({fewest} in study {study!r}), got {select}: "
                            "a block of --select seeds must fit in them", "--select")
    dup = df[df.duplicated(["variant", "seed"], keep=False)]
    if len(dup):
        raise UserError(f"study {study!r} has {len(dup)} runs sharing a variant and a seed; a rung needs one run per "
                        "seed and arm: run the others in a study of their own (--study)", "--study")
    out = output_dir(out_dir)
    rows, counts = tables(df, select)
    (out / "ladder.md").write_text(_markdown(rows, counts, study, select, contexts))
    cols = ["rung", "change", "metric", "n", "failures", "effect_pct", "ci_low", "ci_high", "p", "p_holm", "poi",
            "mcnemar_p", "mcnemar_holm", "family_size", "surv_n", "surv_effect_pct", "surv_p_holm"] + \
        (["select_pct"] if select else [])
    pd.DataFrame(rows)[cols].to_csv(out / "ladder.csv", index=False, float_format="%.6g")
    _figure(rows, out / "ladder.png", select)
    return [f"wrote {out / n}" for n in ("ladder.md", "ladder.csv", "ladder.png")] + stale_note(stale)
