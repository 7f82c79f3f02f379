"""`lbexp report factorial`: which of the authors' choices matter in every context, and which only in
combination (experiment=authors_factorial, a full 2^5 factorial over the ladder's principal changes).

Per seed and cell, the response is the Dropout DNN's paired improvement over the DNN of the same
seed and shared levels (outcomes.improvement: every seed counted); a cell's value is the median
over seeds. With the levels coded -1 (the code's) and +1 (changed), factor F's main effect is
(2 / C) sum_c x_F(c) m_c, the mean of the cell medians at F changed less the mean at F as coded,
and the interaction of F and G is (2 / C) sum_c x_F(c) x_G(c) m_c, half the difference between
F's effect with G changed and with G as coded (Yates' definitions; C = 2^k cells). A simple effect
is F's change in one context of the other factors' levels. Intervals and p values come from a
bootstrap that resamples seeds, each seed with all its cells, so that the cells' dependence through
the shared seed (the same initial weights, masks) is kept; a p value is the two-sided percentile
bootstrap's, 2 min(P*(effect <= 0), P*(effect >= 0)), and Holm's correction covers every effect of
every metric.
"""

import itertools
import math

import numpy as np

from ..errors import UserError
from ..record.columns import shown_in
from . import fmt, fmt_pct, output_dir, stale_note
from .figures import error_bars
from .outcomes import BEYOND, improvement, lift, runs, scores
from .stats import BOOT_RESAMPLES, BOOT_SEED, holm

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


def contrasts(levels):
    """(names, (E, C) weights): every main effect and two-factor interaction as weights on the cell values."""
    x = 2 * np.asarray(levels) - 1
    C, k = x.shape
    names, rows = [], []
    for i in range(k):
        names.append((i,))
        rows.append(2.0 / C * x[:, i])
    for i, j in itertools.combinations(range(k), 2):
        names.append((i, j))
        rows.append(2.0 / C * x[:, i] * x[:, j])
    return names, np.array(rows)


def _cell_medians(Y):
    """Median over seeds (axis -2) of each cell; NaN where a median is a divergence (-inf), where no
    effect is defined."""
    m = np.median(lift(Y), axis=-2)
    return np.where(np.abs(m) >= BEYOND, np.nan, m)


def effects(Y, levels, level=0.95, resamples=BOOT_RESAMPLES, seed=BOOT_SEED):
    """Y: (N seeds, C cells) responses, levels: (C, k). Returns (names, est, lo, hi, p, medians), one entry
    per effect of `contrasts`; est is NaN where a cell's median is a divergence."""
    names, W = contrasts(levels)
    med = _cell_medians(Y)
    est = W @ med
    rng = np.random.default_rng(seed)
    n = Y.shape[0]
    boot = np.empty((resamples, len(names)))
    for start in range(0, resamples, CHUNK):
        b = min(CHUNK, resamples - start)
        idx = rng.integers(0, n, size=(b, n))
        boot[start:start + b] = _cell_medians(Y[idx]) @ W.T
    a = (1 - level) / 2
    undefined = np.isnan(boot).mean(axis=0) > a         # too many resamples without an effect: no interval
    with np.errstate(invalid="ignore"):
        lo = np.where(undefined, np.nan, np.nanquantile(boot, a, axis=0))
        hi = np.where(undefined, np.nan, np.nanquantile(boot, 1 - a, axis=0))
        below = (np.sum(boot <= 0, axis=0) + 1) / (resamples + 1)
        above = (np.sum(boot >= 0, axis=0) + 1) / (resamples + 1)
    p = np.where(np.isnan(est) | undefined, np.nan, np.minimum(1.0, 2 * np.minimum(below, above)))
    return names, est, lo, hi, p, med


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
    """(Y (seeds, 32 cells), levels (32, 5), seeds, diverged (32, 2): each cell's DNN and Dropout DNN
    divergences) from a factorial study's runs (finished and diverged)."""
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
    Y = np.full((len(seeds), len(levels)), np.nan)
    div = np.zeros((len(levels), 2), dtype=int)
    for c, lv in enumerate(levels):
        var = next(v for v, ab in DROPOUT.items() if ab == tuple(lv[:2]))
        drop = out[(out["variant"] == var) & (out[shared] == lv[2:]).all(axis=1)].set_index("seed")
        base = dnn.xs(tuple(lv[2:]), level=shared, drop_level=True) if len(dnn) else dnn
        have = sorted(set(drop.index) & set(base.index))
        if have != seeds:
            raise UserError(f"cell {dict(zip(FACTORS, map(int, lv)))} of study has {len(have)} paired seeds of "
                            f"{len(seeds)}; run: lbexp run --multirun experiment=authors_factorial 'seed=range(0,N)'",
                            "--study")
        b, o = scores(base.loc[seeds], metric), scores(drop.loc[seeds], metric)
        Y[:, c] = improvement(b, o)
        div[c] = np.isposinf(b).sum(), np.isposinf(o).sum()
    return Y, levels, seeds, div


def tables(df):
    """Rows (metric, effect, factors, estimate, lo, hi, p, p_holm, same_sign) and the cell medians per metric."""
    rows, meds = [], {}
    for m in METRICS:
        Y, levels, seeds, div = responses(df, m)
        meds["diverged"] = div
        names, est, lo, hi, p, med = effects(Y, levels)
        meds[m] = med
        for name, e, a, b, q in zip(names, est, lo, hi, p):
            r = {"metric": m, "effect": " x ".join(FACTORS[i] for i in name), "order": len(name), "estimate": e,
                 "lo": a, "hi": b, "p": q, "seeds": len(seeds)}
            if len(name) == 1:
                _, d = simple_effects(med, levels, name[0])
                r["contexts"] = len(d)
                r["same_sign"] = int(np.sum(np.sign(d) == np.sign(e))) if not math.isnan(e) else 0
            rows.append(r)
    for r, adj in zip(rows, holm([r["p"] for r in rows])):
        r["p_holm"] = float(adj)
    return rows, meds


def context_sentences(rows, alpha=0.05):
    """rung -> the sentence the ladder adds: does the rung's change act in every context of the factorial?"""
    out = {}
    for rung, factor in RUNG_FACTOR.items():
        parts = []
        for r in (r for r in rows if r["effect"] == factor):
            sig = not math.isnan(r["p_holm"]) and r["p_holm"] < alpha
            every = r["same_sign"] == r["contexts"]
            parts.append(f"`{r['metric']}` {fmt(r['estimate'], 1)} points [{fmt(r['lo'], 1)}, {fmt(r['hi'], 1)}], Holm "
                         f"p {fmt(r['p_holm'], 4)}, {'significant' if sig else 'not significant'}, the same sign in "
                         f"{r['same_sign']} of {r['contexts']} contexts" + (" (every context)" if every else ""))
        if parts:
            out[rung] = (f" In the factorial ({rows[0]['seeds']} seeds), {WHAT[factor]} moves the improvement by "
                         + "; ".join(parts) + (" (the factorial's Gamma is the DNN's 100, this rung's 40)"
                                               if factor == "gamma" else "") + ".")
    return out


def _markdown(rows, meds, study):
    n = rows[0]["seeds"]
    out = [f"# Which of the authors' choices matter, and where (study `{study}`)", "",
           f"A full 2^{len(FACTORS)} factorial, {n} seeds, both arms in every cell. Response: the Dropout DNN's paired "
           "improvement over the DNN of the same seed, 100 (DNN - Dropout DNN) / DNN, every seed counted (+100 % "
           "where only the DNN diverged, -inf where only the Dropout DNN did, 0 where both did); a cell's value is the "
           "median over seeds. Effects in points of that median (Yates: a main effect is the mean at the changed "
           "level less the mean at the code's; an interaction is half the difference of one factor's effect between "
           "the other's two levels); bootstrap 95 % CIs resampling seeds with all their cells; Holm's correction "
           f"across all {len(rows)} effects.", "", "Factors (the code's level first):", ""]
    out += [f"- `{f}`: {WHAT[f]}" for f in FACTORS]
    out += ["", "## Main effects", "", "| metric | factor | effect (points) | 95 % CI | p | p (Holm) | same sign in |",
            "|---|---|---|---|---|---|---|"]
    for r in (r for r in rows if r["order"] == 1):
        out.append(f"| {r['metric']} | {r['effect']} | {fmt(r['estimate'], 1)} | [{fmt(r['lo'], 1)}, {fmt(r['hi'], 1)}] "
                   f"| {fmt(r['p'], 4)} | {fmt(r['p_holm'], 4)} | {r['same_sign']} of {r['contexts']} contexts |")
    out += ["", "## Two-factor interactions", "", "| metric | factors | effect (points) | 95 % CI | p | p (Holm) |",
            "|---|---|---|---|---|---|"]
    for r in (r for r in rows if r["order"] == 2):
        out.append(f"| {r['metric']} | {r['effect']} | {fmt(r['estimate'], 1)} | [{fmt(r['lo'], 1)}, {fmt(r['hi'], 1)}] "
                   f"| {fmt(r['p'], 4)} | {fmt(r['p_holm'], 4)} |")
    lv = cells()
    out += ["", "## Cells: median percent improvement, and divergences", "",
            "A cell where most seeds diverge in one arm or both measures stability more than approximation: its median "
            "is +100 (only the DNN diverged) or 0 (both did) whatever the finished runs do.", "",
            "| " + " | ".join(FACTORS) + " | " + " | ".join(METRICS) + " | DNN diverged | Dropout DNN diverged |",
            "|" + "---|" * (len(FACTORS) + len(METRICS) + 2)]
    for c, row in enumerate(lv):
        out.append("| " + " | ".join("changed" if v else "code" for v in row) + " | "
                   + " | ".join(fmt_pct(meds[m][c]) for m in METRICS)
                   + f" | {meds['diverged'][c][0]} | {meds['diverged'][c][1]} |")
    out += ["", "Figure: `factorial.png`, each factor's main effect with its CI (top) and the two-factor interactions "
            "(bottom) per metric."]
    return "\n".join(out) + "\n"


def _figure(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, len(METRICS), figsize=(11, 6.2), constrained_layout=True)
    k = len(FACTORS)
    for col, m in enumerate(METRICS):
        main = [r for r in rows if r["metric"] == m and r["order"] == 1]
        ax = axes[0, col]
        y = np.array([r["estimate"] for r in main])
        err = error_bars(y, [r["lo"] for r in main], [r["hi"] for r in main])
        ax.errorbar(range(k), y, yerr=err, fmt="o", capsize=3)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xticks(range(k), FACTORS, fontsize=7)
        ax.set_title(f"{m}: main effects (points)", fontsize=9)
        M = np.full((k, k), np.nan)
        for r in (r for r in rows if r["metric"] == m and r["order"] == 2):
            i, j = (FACTORS.index(f) for f in r["effect"].split(" x "))
            M[i, j] = M[j, i] = r["estimate"]
        ax = axes[1, col]
        lim = np.nanmax(np.abs(M)) if np.isfinite(M).any() else 1.0
        im = ax.imshow(M, cmap="RdBu", vmin=-lim, vmax=lim)
        for i, j in itertools.product(range(k), range(k)):
            if np.isfinite(M[i, j]):
                ax.text(j, i, f"{M[i, j]:.1f}", ha="center", va="center", fontsize=6)
        ax.set_xticks(range(k), FACTORS, fontsize=6, rotation=45)
        ax.set_yticks(range(k), FACTORS, fontsize=6)
        ax.set_title(f"{m}: interactions (points)", fontsize=9)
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
    rows, meds = tables(df)
    (out / "factorial.md").write_text(_markdown(rows, meds, study))
    pd.DataFrame(rows).drop(columns=["order"]).to_csv(out / "factorial.csv", index=False, float_format="%.6g")
    _figure(rows, out / "factorial.png")
    return [f"wrote {out / n}" for n in ("factorial.md", "factorial.csv", "factorial.png")] + stale_note(stale)
