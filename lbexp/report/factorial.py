"""`lbexp report factorial`: which of the authors' choices matter in every context, and which only in
combination (experiment=authors_factorial, a full 2^5 factorial over the ladder's principal changes).

Two parts per seed and cell, so that an effect on failure and an effect on performance are never
added into one number (a cell's median of outcome-coded improvements sits on the atoms 0 and +100
where most seeds diverge, and one seed can move it by 100 points):
- failure: the discordance d = [the DNN diverged] - [the Dropout DNN diverged] (+1, -1, or 0 where
  both or neither did); a cell's value is its mean over seeds, the Dropout DNN's reduction of the
  divergence rate, in points (each arm's rate is shown with its Wilson interval). It does not
  depend on the metric.
- performance: the log ratio log(DNN / Dropout DNN) (signed_rank.py's scale) over the seeds where
  both arms finished; a cell's value is its median over them (a continuous value: no atoms), NaN
  where none finished.
With the levels coded -1 (the code's) and +1 (changed), factor F's main effect is
(2 / C) sum_c x_F(c) m_c, the mean of the cell values at F changed less the mean at F as coded,
and the interaction of F and G is (2 / C) sum_c x_F(c) x_G(c) m_c, half the difference between
F's effect with G changed and with G as coded (Yates' definitions; C = 2^k cells). A simple effect
is F's change in one context of the other factors' levels. Intervals and p values come from a
bootstrap that resamples seeds, each seed with all its cells (the cells' dependence through the
shared seed, the same initial weights and masks, is kept): p is the two-sided bootstrap test of
0, min(1, 2 min(#{B* <= 0} + 1, #{B* >= 0} + 1) / (R + 1)), and the interval is the set of
values that test does not reject, so that it excludes 0 exactly where p < alpha. Holm's correction
runs within two families declared here: the failure effects, and the performance effects of
every metric.
"""

import itertools
import math

import numpy as np

from ..errors import UserError
from ..record.columns import shown_in
from . import fmt, fmt_pct, output_dir, stale_note
from .figures import error_bars
from .levels import ALPHA
from .outcomes import diverged, log_ratio, runs, scores
from .signed_rank import percent
from .stats import BOOT_RESAMPLES, BOOT_SEED, family_lines, holm_by, wilson

STUDY = "authors_factorial"
METRICS = shown_in("paper")
DNN = "factorial_dnn"
# the dropout arm's variants and their levels of (masks, gamma)
DROPOUT = {"factorial_dropout": (0, 0), "factorial_dropout_held": (1, 0), "factorial_dropout_g100": (0, 1),
           "factorial_dropout_held_g100": (1, 1)}
# the shared factors: the column that tells their level, and its changed value
SHARED = (("solver", "solver.method", "rk4"), ("gains", "gains.ke", 10.5), ("setup", "plant.name", "paper"))
FACTORS = ("masks", "gamma", "solver", "gains", "setup")
WHAT = {"masks": "masks held for their period (not one step, then zeros)",
        "gamma": "the dropout arm's Gamma after 2 s: the DNN's 100 (not 20)",
        "solver": "RK4 at 1e-3 s (not Euler at 0.01 s)", "gains": "the paper's k_e, k_s (not the code's)",
        "setup": "the paper's plant and network (not the code's five states, 25 layers)"}
# the ladder's rungs whose change is a factor here (rung 4 sets Gamma 40, the factor the DNN's 100)
RUNG_FACTOR = {3: "masks", 4: "gamma", 5: "solver", 6: "gains", 8: "setup"}
CHUNK = 500


def cells(k=len(FACTORS)):
    """The 2^k cells' levels, (C, k) of 0/1, in lexicographic order."""
    return np.array(list(itertools.product((0, 1), repeat=k)), dtype=int)


def contrasts(levels, usable=None):
    """(names, (E, C) weights, contexts): every main effect and two-factor interaction as weights on the
    cell values, over the contexts (levels of the other factors) whose cells are all `usable` (default:
    every cell). A main effect is the mean over its usable contexts of the simple effect m(F changed) -
    m(F as coded); an interaction, of half the difference of F's simple effects between G's two levels.
    With every cell usable these are Yates' (2 / C) sum_c x_F(c) m_c and (2 / C) sum_c x_F x_G m_c; a
    row of NaN where no context is usable."""
    levels = np.asarray(levels)
    C, k = levels.shape
    usable = np.ones(C, bool) if usable is None else np.asarray(usable, bool)
    index = {tuple(row): c for c, row in enumerate(levels)}

    def cell(row, levels_of=None):
        """The cell of `row` with the factors of `levels_of` ({factor: level}) set."""
        row = row.copy()
        for i, v in (levels_of or {}).items():
            row[i] = v
        return index[tuple(row)]
    names, rows, used = [], [], []
    for i in range(k):
        w, n = np.zeros(C), 0
        for row in levels[levels[:, i] == 0]:
            c0, c1 = cell(row), cell(row, {i: 1})
            if usable[c0] and usable[c1]:
                w[c1] += 1.0
                w[c0] -= 1.0
                n += 1
        names.append((i,))
        rows.append(w / n if n else np.full(C, np.nan))
        used.append(n)
    for i, j in itertools.combinations(range(k), 2):
        w, n = np.zeros(C), 0
        for row in levels[(levels[:, i] == 0) & (levels[:, j] == 0)]:
            cs = {(a, b): cell(row, {i: a, j: b}) for a in (0, 1) for b in (0, 1)}
            if all(usable[c] for c in cs.values()):
                for (a, b), c in cs.items():
                    w[c] += 0.5 if a == b else -0.5
                n += 1
        names.append((i, j))
        rows.append(w / n if n else np.full(C, np.nan))
        used.append(n)
    return names, np.array(rows), used


# a cell enters the performance part's contrasts where at least this many seeds finished in both arms:
# fewer are too few for a median, and a resample would often hold none
MIN_FINISHED = 10
FAMILIES = {"failure": "the effects on the divergence rates (one set: divergence does not depend on the metric)",
            "performance": "the effects on the log ratio where both arms finished, every metric"}


def failure_response(dnn, dropout):
    """(seeds, cells) of +1 (only the DNN diverged), -1 (only the Dropout DNN), 0 (both or neither), from
    the two arms' scores (+inf where diverged)."""
    return diverged(dnn).astype(float) - diverged(dropout).astype(float)


def performance_response(dnn, dropout):
    """(seeds, cells) log ratios log(dnn / dropout) where both finished, NaN elsewhere."""
    fin = ~diverged(dnn) & ~diverged(dropout)
    return np.where(fin, log_ratio(dnn, dropout), np.nan)


def failure_cells(F):
    """Each cell's mean discordance over seeds (axis -2), in points: the Dropout DNN's reduction of the
    divergence rate."""
    return 100.0 * np.mean(F, axis=-2)


def performance_cells(L):
    """Each cell's median over its finished seeds (axis -2, NaN skipped), NaN where none finished."""
    s = np.sort(L, axis=-2)                   # NaNs sort last
    k = np.sum(~np.isnan(L), axis=-2, keepdims=True)
    lo = np.take_along_axis(s, np.maximum((k - 1) // 2, 0), axis=-2)
    hi = np.take_along_axis(s, np.maximum(k // 2, 0), axis=-2)
    return np.where(k > 0, 0.5 * (lo + hi), np.nan)[..., 0, :]


ROUNDING = 1e-12     # relative: what separates two sums of the same numbers in another order, and no more


def bootstrap_test(boot, est, alpha=ALPHA):
    """(lo, hi, p) per column of bootstrap replicates `boot` (R, E): the two-sided bootstrap p of 0 and
    the set of values that test does not reject at alpha (module docstring), so that the
    interval excludes 0 exactly where p < alpha. NaN where est is NaN or more than alpha / 2 of the
    replicates are undefined (a resample without a value: too few for an interval)."""
    E = boot.shape[1]
    lo, hi, p = np.full(E, np.nan), np.full(E, np.nan), np.full(E, np.nan)
    for e in range(E):
        b = np.sort(boot[:, e][~np.isnan(boot[:, e])])
        R = len(b)
        if math.isnan(est[e]) or R < (1 - alpha / 2) * len(boot[:, e]) or R == 0:
            continue
        # the smallest count c with 2 (c + 1) / (R + 1) >= alpha: a value t is accepted where at least
        # c replicates lie on each side of it (at or beyond t)
        c = next(c for c in range(R + 1) if 2 * (c + 1) / (R + 1) >= alpha)
        lo[e], hi[e] = (b[c - 1], b[R - c]) if c > 0 else (-math.inf, math.inf)
        # a bound that rounding alone puts past the estimate (1e-16 away: the replicates' contrasts
        # are summed in another order) is the estimate: an interval contains its own estimate
        tol = ROUNDING * max(1.0, abs(est[e]))
        if 0 < lo[e] - est[e] <= tol:
            lo[e] = est[e]
        if 0 < est[e] - hi[e] <= tol:
            hi[e] = est[e]
        below, above = int(np.sum(b <= 0)), int(np.sum(b >= 0))
        p[e] = min(1.0, 2 * (min(below, above) + 1) / (R + 1))
    return lo, hi, p


def _contrast(v, W):
    """The effects W @ v of cell values v (leading axes kept): NaN where a cell an effect uses has none."""
    return np.where(np.isnan(v) @ (W != 0).T, np.nan, np.nan_to_num(v, nan=0.0) @ W.T)


def effects(Y, levels, cell_values, usable=None, alpha=ALPHA, resamples=BOOT_RESAMPLES, seed=BOOT_SEED):
    """Y: (N seeds, C cells) responses, levels: (C, k), cell_values: Y -> (C,) (vectorised over leading
    axes), usable: the cells the contrasts may use (`contrasts`). Returns (names, est, lo, hi, p, cell
    values, contexts), one entry per effect; est is NaN where a cell it uses has no value."""
    names, W, used = contrasts(levels, usable)
    med = cell_values(Y)
    est = _contrast(med, W)
    rng = np.random.default_rng(seed)
    n = Y.shape[0]
    boot = np.empty((resamples, len(names)))
    for start in range(0, resamples, CHUNK):
        b = min(CHUNK, resamples - start)
        idx = rng.integers(0, n, size=(b, n))
        boot[start:start + b] = _contrast(cell_values(Y[idx]), W)
    lo, hi, p = bootstrap_test(boot, est, alpha)
    return names, est, lo, hi, p, med, used


def simple_effects(med, levels, i):
    """Factor i's change in each context of the others: (contexts as level tuples, differences)."""
    levels = np.asarray(levels)
    ctx, diff = [], []
    for c, row in enumerate(levels):
        if row[i] == 0:
            other = row.copy()
            other[i] = 1
            c1 = int(np.flatnonzero((levels == other).all(axis=1))[0])
            ctx.append(tuple(np.delete(row, i)))
            diff.append(med[c1] - med[c])
    return ctx, np.array(diff)


def responses(df, metric):
    """(dnn, dropout (seeds, 32 cells): each arm's scores, +inf where diverged, levels (32, 5), seeds) from
    a factorial study's runs (finished and diverged)."""
    out = runs(df).copy()
    for name, col, changed in SHARED:
        out[name] = (out[col] == changed).astype(int)
    shared = [name for name, _, _ in SHARED]
    dup = out[out.duplicated(["variant", "seed", *shared], keep=False)]
    if len(dup):
        raise UserError(f"the factorial's study has {len(dup)} runs sharing a variant, a seed and the factors' "
                        "levels: a cell needs one run per seed and arm; run the others in a study of their own", "--study")
    dnn = out[out["variant"] == DNN].set_index(["seed", *shared])
    levels = cells()
    seeds = sorted(set(dnn.index.get_level_values("seed")))
    base_s, drop_s = np.full((len(seeds), len(levels)), np.nan), np.full((len(seeds), len(levels)), np.nan)
    for c, lv in enumerate(levels):
        var = next(v for v, ab in DROPOUT.items() if ab == tuple(lv[:2]))
        drop = out[(out["variant"] == var) & (out[shared] == lv[2:]).all(axis=1)].set_index("seed")
        base = dnn.xs(tuple(lv[2:]), level=shared, drop_level=True) if len(dnn) else dnn
        have = sorted(set(drop.index) & set(base.index))
        if have != seeds:
            raise UserError(f"cell {dict(zip(FACTORS, map(int, lv)))} of study has {len(have)} paired seeds of "
                            f"{len(seeds)}; run: lbexp run --multirun experiment=authors_factorial 'seed=range(0,N)'",
                            "--study")
        base_s[:, c], drop_s[:, c] = scores(base.loc[seeds], metric), scores(drop.loc[seeds], metric)
    return base_s, drop_s, levels, seeds


def _rows(part, metric, res, levels, seeds, usable=None):
    names, est, lo, hi, p, cellv, used = res
    if usable is not None:          # the simple effects of the contexts the contrasts use
        cellv = np.where(usable, cellv, np.nan)
    out = []
    for name, e, a, b, q, n in zip(names, est, lo, hi, p, used):
        r = {"part": part, "metric": metric, "effect": " x ".join(FACTORS[i] for i in name), "order": len(name),
             "estimate": e, "lo": a, "hi": b, "p": q, "seeds": seeds, "contexts": n}
        if len(name) == 1:           # in how many of the usable contexts the simple effect has the estimate's sign
            _, d = simple_effects(cellv, levels, name[0])
            d = d[~np.isnan(d)]
            r["same_sign"] = int(np.sum(np.sign(d) == np.sign(e))) if not math.isnan(e) else 0
        out.append(r)
    return out


def analyse(levels, metrics):
    """(rows, cells) of the two parts from each metric's arms (metrics: {metric: (dnn, dropout)}): the failure
    part once (from the first metric's statuses), the performance part per metric; rows carry part,
    metric ("divergence" for the failure part), effect, order, estimate, lo, hi, p, p_holm, and for
    main effects contexts and same_sign. Estimates: failure in points of the divergence rate,
    performance in log ratio."""
    first = next(iter(metrics.values()))
    n = first[0].shape[0]
    F = failure_response(*first)
    res = effects(F, levels, failure_cells)
    rows = _rows("failure", "divergence", res, levels, n)
    cellv = {"failure": res[5], "dnn_diverged": diverged(first[0]).sum(axis=0),
             "dropout_diverged": diverged(first[1]).sum(axis=0)}
    for m, (b, o) in metrics.items():
        finished = (~diverged(b) & ~diverged(o)).sum(axis=0)
        usable = finished >= MIN_FINISHED
        res = effects(performance_response(b, o), levels, performance_cells, usable=usable)
        rows += _rows("performance", m, res, levels, n, usable)
        cellv[m] = res[5]
        cellv[m + "_finished"] = finished
    adj = holm_by([r["p"] for r in rows], [r["part"] for r in rows])
    for r, a in zip(rows, adj):
        r["p_holm"] = float(a)
    return rows, cellv


def tables(df):
    """(rows, cells): `analyse` of a factorial study's runs."""
    metrics, levels = {}, cells()
    for m in METRICS:
        b, o, levels, _ = responses(df, m)
        metrics[m] = (b, o)
    return analyse(levels, metrics)


def acts_on(rows, alpha=ALPHA):
    """effect -> "failure", "performance (metrics)", "both (...)" or "neither": where its Holm-corrected
    p falls below alpha."""
    out = {}
    for eff in dict.fromkeys(r["effect"] for r in rows):
        sig = [r for r in rows if r["effect"] == eff and not math.isnan(r["p_holm"]) and r["p_holm"] < alpha]
        fail = any(r["part"] == "failure" for r in sig)
        perf = [r["metric"] for r in sig if r["part"] == "performance"]
        out[eff] = ("both" if fail and perf else "failure" if fail else "performance" if perf else "neither") + \
            (f" ({', '.join(perf)})" if perf else "")
    return out


def _fmt_effect(r, digits=1):
    """An estimate and its interval as shown: points of divergence rate, or the log ratio as a percent."""
    f = (lambda v: fmt(v, digits)) if r["part"] == "failure" else (lambda v: fmt_pct(percent(v)))
    return f"{f(r['estimate'])} [{f(r['lo'])}, {f(r['hi'])}]"


def context_sentences(rows, alpha=ALPHA):
    """rung -> the sentence the ladder adds: does the rung's change act in every context of the factorial,
    on failure, on performance?"""
    out = {}
    for rung, factor in RUNG_FACTOR.items():
        parts = []
        for r in (r for r in rows if r["effect"] == factor):
            sig = not math.isnan(r["p_holm"]) and r["p_holm"] < alpha
            what = "the divergence rate's reduction" if r["part"] == "failure" else f"`{r['metric']}` where both finished"
            unit = " points" if r["part"] == "failure" else " %"
            parts.append(f"{what} {_fmt_effect(r)}{unit}, Holm p {fmt(r['p_holm'], 4)}, "
                         f"{'significant' if sig else 'not significant'}, the same sign in {r['same_sign']} of "
                         f"{r['contexts']} contexts" + (" (every context)" if r["same_sign"] == r["contexts"] else ""))
        if parts:
            out[rung] = (f" In the factorial ({rows[0]['seeds']} seeds), {WHAT[factor]} moves "
                         + "; ".join(parts) + (" (the factorial's Gamma is the DNN's 100, this rung's 40)"
                                               if factor == "gamma" else "") + ".")
    return out


def _markdown(rows, cellv, study):
    n = rows[0]["seeds"]
    act = acts_on(rows)
    sizes = {part: sum(not math.isnan(r["p"]) for r in rows if r["part"] == part) for part in FAMILIES}
    out = [f"# Which of the authors' choices matter, and where (study `{study}`)", "",
           f"A full 2^{len(FACTORS)} factorial, {n} seeds, both arms in every cell, in two parts that are never added: "
           "**failure**, per seed +1 where only the DNN diverged, -1 where only the Dropout DNN did, 0 where both or "
           "neither did, a cell's value its mean (the Dropout DNN's reduction of the divergence rate, in points); "
           "and **performance**, per seed the log ratio log(DNN / Dropout DNN) where both arms finished, a cell's "
           "value its median over those seeds, shown as the percent improvement 100 (1 - exp(-x)) it means; a "
           f"cell where fewer than {MIN_FINISHED} seeds finished in both arms has no performance value the effects use, "
           "and a performance effect is the mean over the contexts of the other factors whose cells all have one "
           "(their number is shown: with every cell these are Yates' contrasts). "
           "Effects (Yates: a main effect is the mean at the changed level less the mean at the code's; an "
           "interaction is half the difference of one factor's effect between the other's two levels); bootstrap "
           "resampling seeds with all their cells; the interval is the set of values the bootstrap test does not "
           f"reject, so it excludes 0 exactly where p < {ALPHA:g}. Holm families, declared in "
           "lbexp/report/factorial.py before any data is read:", ""]
    out += family_lines(FAMILIES, sizes)
    out += ["", "Factors (the code's level first):", ""]
    out += [f"- `{f}`: {WHAT[f]}" for f in FACTORS]
    out += ["", "## What each effect acts on", "", f"| effect | acts on (Holm p < {ALPHA:g}) |", "|---|---|"]
    out += [f"| {e} | {a} |" for e, a in act.items()]
    for order, title in ((1, "Main effects"), (2, "Two-factor interactions")):
        out += ["", f"## {title}", "", "| part | metric | effect | estimate [95 % CI] | p | p (Holm) | "
                + ("same sign in |" if order == 1 else "contexts |"), "|---|---|---|---|---|---|---|"]
        for r in (r for r in rows if r["order"] == order):
            unit = " points" if r["part"] == "failure" else " %"
            out.append(f"| {r['part']} | {r['metric']} | {r['effect']} | {_fmt_effect(r)}{unit} | {fmt(r['p'], 4)} | "
                       f"{fmt(r['p_holm'], 4)} | " + (f"{r['same_sign']} of {r['contexts']} contexts |" if order == 1
                                                      else f"{r['contexts']} |"))
    lv = cells()
    out += ["", "## Cells", "",
            f"Each arm's divergences of {n} seeds with the Wilson 95 % interval of the rate, the failure part's value "
            "(points), and per metric the performance part's value (percent) over the seeds where both finished "
            "(how many in parentheses).", "",
            "| " + " | ".join(FACTORS) + " | DNN diverged | Dropout DNN diverged | failure (points) | "
            + " | ".join(METRICS) + " |", "|" + "---|" * (len(FACTORS) + 3 + len(METRICS))]
    for c, row in enumerate(lv):
        rates = []
        for k in ("dnn_diverged", "dropout_diverged"):
            _, a, b = wilson(int(cellv[k][c]), n)
            rates.append(f"{int(cellv[k][c])} [{fmt(100 * a, 0)}, {fmt(100 * b, 0)} %]")
        out.append("| " + " | ".join("changed" if v else "code" for v in row) + " | " + " | ".join(rates)
                   + f" | {fmt(cellv['failure'][c], 1)} | "
                   + " | ".join(f"{fmt_pct(percent(cellv[m][c]))} ({int(cellv[m + '_finished'][c])})" for m in METRICS)
                   + " |")
    out += ["", "Figure: `factorial.png`, each factor's main effect with its CI (top) and the two-factor interactions "
            "(bottom), for the failure part and per metric for the performance part."]
    return "\n".join(out) + "\n"


def _figure(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = [("failure", "divergence")] + [("performance", m) for m in METRICS]
    fig, axes = plt.subplots(2, len(panels), figsize=(3.2 * len(panels), 6.2), constrained_layout=True)
    k = len(FACTORS)
    for col, (part, m) in enumerate(panels):
        unit = "points" if part == "failure" else "log ratio"
        mine = [r for r in rows if r["part"] == part and r["metric"] == m]
        main = [r for r in mine if r["order"] == 1]
        ax = axes[0, col]
        y = np.array([r["estimate"] for r in main])
        err = error_bars(y, [r["lo"] for r in main], [r["hi"] for r in main])
        ax.errorbar(range(k), y, yerr=err, fmt="o", capsize=3)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xticks(range(k), FACTORS, fontsize=7)
        ax.set_title(f"{part}{'' if part == 'failure' else ': ' + m}: main effects ({unit})", fontsize=8)
        M = np.full((k, k), np.nan)
        for r in (r for r in mine if r["order"] == 2):
            i, j = (FACTORS.index(f) for f in r["effect"].split(" x "))
            M[i, j] = M[j, i] = r["estimate"]
        ax = axes[1, col]
        lim = np.nanmax(np.abs(M)) if np.isfinite(M).any() else 1.0
        im = ax.imshow(M, cmap="RdBu", vmin=-lim, vmax=lim)
        for i, j in itertools.product(range(k), range(k)):
            if np.isfinite(M[i, j]):
                ax.text(j, i, f"{M[i, j]:.2g}", ha="center", va="center", fontsize=6)
        ax.set_xticks(range(k), FACTORS, fontsize=6, rotation=45)
        ax.set_yticks(range(k), FACTORS, fontsize=6)
        ax.set_title(f"interactions ({unit})", fontsize=8)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.savefig(path, dpi=130, metadata={"Software": None})
    plt.close(fig)


def study_runs(store, study):
    summary, stale = store.current()
    df = summary[summary["study"] == study]
    want = {DNN, *DROPOUT}
    missing = sorted(want - set(df["variant"]))
    if missing:
        what = f"lacks variants {', '.join(missing)}" if len(df) else "has no runs"
        raise UserError(f"study {study!r} {what}; run: lbexp run --multirun experiment=authors_factorial "
                        "'seed=range(0,N)'" + (f" --study {study}" if study != STUDY else ""), "--study")
    return df, stale


def write_factorial_report(store, study, out_dir):
    import pandas as pd
    df, stale = study_runs(store, study)
    out = output_dir(out_dir)
    rows, cellv = tables(df)
    (out / "factorial.md").write_text(_markdown(rows, cellv, study))
    pd.DataFrame(rows).drop(columns=["order"]).to_csv(out / "factorial.csv", index=False, float_format="%.6g")
    _figure(rows, out / "factorial.png")
    return [f"wrote {out / n}" for n in ("factorial.md", "factorial.csv", "factorial.png")] + stale_note(stale)
