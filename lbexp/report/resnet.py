"""`lbexp report resnet`: the Lb-ResNet paper's claim (about 64 % better tracking and function
approximation than the fully connected network) tested over seeds (experiment=resnet_main).

Two protocols side by side, from the same runs:
- paired by seed, every seed counting (a divergence is the worst outcome: report/outcomes.py):
  per comparison and metric the reports' one paired procedure (report/signed_rank.py: the
  Hodges-Lehmann shift of log(base / other) as a percent, the interval that inverts its signed-rank
  test, p), Holm-adjusted within the families FAMILY declares, and McNemar's test of the
  divergences (report/stats.py);
- the code's selection (Main_Comparative_Simulation.m): each architecture keeps, among all N seeds,
  the run of lowest e_rms^2 + 0.01 u_rms^2 (a diverged run's cost +inf), and the improvement
  between the two kept runs is what it reports; and the same over blocks of 10 seeds (the median
  over blocks), to show how much that one number moves.
No new runs.
"""

import math

import numpy as np

from ..errors import UserError
from ..record.columns import shown_in
from ..status import Status
from . import fmt, fmt_pct, output_dir, stale_note
from .ladder import kept_run, select_improvement
from .levels import ALPHA
from .outcomes import DIVERGED, improvement, runs, scores
from .stats import family_sizes, paired_table, pairs_note

METRICS = shown_in("resnet")
# (base, other): the improvement of `other` over `base`
COMPARISONS = (("resnet_chain", "resnet_res"), ("resnet_chain", "resnet_mono"), ("resnet_mono", "resnet_res"),
               ("resnet_frozen", "resnet_res"), ("resnet_frozen", "resnet_chain"), ("resnet_feedback", "resnet_res"),
               ("resnet_feedback", "resnet_chain"))
VARIANTS = tuple(dict.fromkeys(v for pair in COMPARISONS for v in pair))
# the Holm families, declared before any data is read: each comparison's (and its McNemar test's)
FAMILY = {("resnet_chain", "resnet_res"): "the paper's claim",
          ("resnet_chain", "resnet_mono"): "architecture", ("resnet_mono", "resnet_res"): "architecture",
          **{c: "null baselines" for c in COMPARISONS[3:]}}
CLAIM_PCT = 64.0
BLOCK = 10


def tables(df):
    sides = {v: runs(df[df["variant"] == v]).set_index("seed") for v in VARIANTS}
    counts = [{"variant": v, "runs": len(s), "diverged": int((s["status"] == DIVERGED).sum()),
               "learn_layers": float(np.median(s["learn_layers"])) if len(s) else math.nan} for v, s in sides.items()]
    pairs = [({"base": b, "other": o, "family": FAMILY[b, o]}, sides[b], sides[o]) for b, o in COMPARISONS]
    rows = paired_table(pairs, list(METRICS))
    selected = {}                     # the code's selection, once a comparison: its kept runs and blocks
    for b, o in COMPARISONS:
        selected[b, o] = (kept_run(sides[b]), kept_run(sides[o]), select_improvement(sides[b], sides[o], BLOCK, METRICS))
    for r in rows:
        kb, ko, blocks = selected[r["base"], r["other"]]
        r["select_all_pct"] = improvement(scores(kb, r["metric"]), scores(ko, r["metric"]))[0]
        r["select_all_seeds"] = (int(kb.index[0]), int(ko.index[0]))
        r["select_block_pct"], r["select_blocks"] = blocks[r["metric"]]
    return rows, counts


LEARNERS = ("resnet_res", "resnet_chain", "resnet_mono")


def learning(store, df):
    """Which blocks learn: per architecture and weight layer (b{p}_{j}: block p, V_j), over its finished
    runs, the median of moved_* at the horizon (||V_j(T) - V_j(0)|| / ||V_j(0)||) and of jac_* averaged
    over the run (||d Phi / d V_j||_F; core/learning.py). Diverged runs are left out (their table is
    NaN after the divergence); `runs` says how many remain."""
    import pandas as pd
    out = []
    for v in LEARNERS:
        ok = df[(df["variant"] == v) & (df["status"] == Status.OK)]
        tabs = [(rid, store.layers(rid)) for rid in ok["run_id"]]
        tabs = [(rid, t) for rid, t in tabs if t is not None and len(t)]
        if not tabs:
            continue
        names = [c[len("moved_"):] for c in tabs[0][1].columns if c.startswith("moved_")]
        # every table of an architecture has its layers' columns (one network shape): one that
        # lacks one was not written by lbexp, and is named rather than a KeyError
        for rid, t in tabs:
            lacks = [c for n in names for c in (f"moved_{n}", f"jac_{n}") if c not in t.columns]
            if lacks:
                raise UserError(f"the layer table of run {rid} lacks {lacks[0]}, which the other runs of {v} "
                                "have: restore the file or rerun the run with --force", "run_id")
        tabs = [t for _, t in tabs]
        for name in names:
            moved = [float(t[f"moved_{name}"].iloc[-1]) for t in tabs]
            jac = [float(t[f"jac_{name}"].mean()) for t in tabs]
            out.append({"variant": v, "layer": name, "runs": len(tabs), "moved": float(np.median(moved)),
                        "jac": float(np.median(jac))})
    return pd.DataFrame(out, columns=["variant", "layer", "runs", "moved", "jac"])


def _learning_markdown(lt):
    if lt.empty:
        return []
    out = ["## Which blocks learn", "",
           "Per weight layer (`b{p}_{j}`: block p's V_j), over each architecture's finished runs: the median "
           "relative change at the horizon, ||V_j(T) - V_j(0)|| / ||V_j(0)||, and the median over runs of the "
           "time-mean ||d Phi / d V_j||_F.", ""]
    for v, g in lt.groupby("variant", sort=False):
        out += [f"`{v}` ({int(g['runs'].iloc[0])} finished runs): " + ", ".join(
            f"{r.layer} {r.moved:.3g} / {r.jac:.3g}" for r in g.itertuples()), ""]
    return out


def _markdown(rows, counts, study, lt):
    out = [f"# The Lb-ResNet's claim over seeds (study `{study}`)", "",
           f"The paper reports about {CLAIM_PCT:.0f} % better tracking and function approximation for the ResNet "
           "than for the fully connected network (the code's `Ful`: lbexp's `resnet_chain`). Improvement of "
           "`other` over `base`: per seed the log ratio log(base / other), a diverged run the worst outcome (+inf where "
           "only the base diverged, -inf where only the other did, 0 where both did); its Hodges-Lehmann shift as a "
           "percent, the 95 % interval that inverts the Wilcoxon signed-rank test (it excludes 0 exactly where "
           f"p < {ALPHA:g}), p Holm-adjusted within its family. The families, declared in lbexp/report/resnet.py before "
           "any data is read: " + "; ".join(f"**{f}** ({family_sizes(rows).get(f, 0)} tests)"
                                            for f in dict.fromkeys(FAMILY.values())) + ".", "",
           "| variant | runs | diverged | median learn_layers |", "|---|---|---|---|"]
    out += [f"| {c['variant']} | {c['runs']} | {c['diverged']} | {fmt(c['learn_layers'], 0)} |" for c in counts]
    out += ["", "| base | other | metric | pairs | effect % | 95 % CI | Holm p | McNemar Holm p | code's selection, "
            "best of all % (kept seeds) | best of 10, median over blocks % |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['base']} | {r['other']} | `{r['metric']}` | {pairs_note(r)} | {fmt_pct(r['effect'])} | "
                   f"[{fmt_pct(r['lo'])}, {fmt_pct(r['hi'])}] | {fmt(r['p_holm'], 3)} | {fmt(r['mcnemar_holm'], 3)} | "
                   f"{fmt_pct(r['select_all_pct'])} ({r['select_all_seeds'][0]}, {r['select_all_seeds'][1]}) | "
                   f"{fmt_pct(r['select_block_pct'])} ({r['select_blocks']} blocks) |")
    out += ["", "The code's selection: each arm keeps its run of lowest e_rms^2 + 0.01 u_rms^2 among the seeds "
            "(Main_Comparative_Simulation.m), and the two kept runs are compared alone.", ""]
    out += _learning_markdown(lt)
    return "\n".join(out)


def write_resnet_report(store, study, out_dir):
    import pandas as pd
    summary, stale = store.current()
    df = summary[summary["study"] == study]
    missing = [v for v in VARIANTS if v not in set(df["variant"])]
    if missing:
        raise UserError(f"study {study!r} lacks variants {', '.join(missing)}; run: lbexp run --multirun "
                        "experiment=resnet_main 'seed=range(0,100)'" + (f" study={study}" if study != "resnet_main" else ""),
                        "--study")
    out = output_dir(out_dir)
    rows, counts = tables(df)
    lt = learning(store, df)
    (out / "resnet.md").write_text(_markdown(rows, counts, study, lt))
    lt.to_csv(out / "layers.csv", index=False, float_format="%.6g")
    cols = ["base", "other", "metric", "family", "n", "failures", "effect", "lo", "hi", "p_holm", "mcnemar_holm", "select_all_pct",
            "select_block_pct", "select_blocks"]
    pd.DataFrame(rows)[cols].to_csv(out / "resnet.csv", index=False, float_format="%.6g")
    return [f"wrote {out / n}" for n in ("resnet.md", "resnet.csv", "layers.csv")] + stale_note(stale)
