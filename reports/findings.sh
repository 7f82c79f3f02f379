#!/usr/bin/env bash
# Regenerates every figure of docs/findings.md into reports/findings/ (20 minutes to an hour on 2 cores from
# an empty store, as fast as the machine is; docs/findings.md; the fair comparisons need the tune extra: pip install '.[tune]').
#   bash reports/findings.sh [STORE]      (default store: runs/)
set -euo pipefail
S=${1:-runs}
OUT=reports/findings
lbexp run --multirun experiment=paper_table1 'seed=range(0,100)' --store "$S" -q
for e in ablate_keep ablate_period ablate_window ablate_init ablate_solver; do
  lbexp run --multirun experiment=$e 'seed=range(0,30)' --store "$S" -q
done
lbexp report paper --store "$S" --out "$OUT/paper"
g() { lbexp report grid --store "$S" --out "$OUT/grid" "$@"; }
for m in e_rms offtraj_rms; do
  g --study ablate_keep --x dropout.keep --metric $m
  g --study ablate_period --x dropout.period --metric $m
  g --study ablate_window --x dropout.until --metric $m
  g --study ablate_init --x network.init_std --y variant --metric $m
done
for m in e_rms ferr_rms u_paper; do
  for s in euler rk4; do
    g --study ablate_solver --x solver.dt --y variant --where solver.method=$s --metric $m
  done
done
lbexp converge variant=dnn offtraj.points=0 solver.dt=1e-3 --seeds 8 --store "$S" -q > "$OUT/converge_dnn_1e-3.md"
lbexp converge variant=dnn offtraj.points=0 solver.dt=2.5e-4 --seeds 8 --store "$S" -q > "$OUT/converge_dnn_2.5e-4.md"
lbexp converge variant=dropout offtraj.points=0 solver.dt=1e-3 --seeds 8 --store "$S" -q > "$OUT/converge_dropout_1e-3.md"
# the authors' experiment (seed 0 is the authors' own run) and the attribution ladder (docs/authors-code.md)
lbexp run --multirun experiment=authors_main 'seed=range(0,100)' --store "$S" -q
mkdir -p "$OUT/authors"
lbexp ls --study authors_main --where seed=0 --columns variant,seed,status,e_rms,ferr_rms,u_paper --store "$S" \
  > "$OUT/authors/seed0.txt"
lbexp query "select variant, count(*) as runs, count(*) filter (where status = 'ok') as ok, median(e_rms) filter (where status = 'ok') as e_rms, median(ferr_rms) filter (where status = 'ok') as ferr_rms, median(u_paper) filter (where status = 'ok') as u_paper, median(theta_moved) as theta_moved, median(learn_layers) as learn_layers, median(sat_share) as sat_share from runs_labelled where study = 'authors_main' group by 1 order by 1" \
  --store "$S" > "$OUT/authors/medians.txt"
lbexp run --multirun experiment=authors_ladder 'seed=range(0,100)' --store "$S" -q
# the factorial over the ladder's principal changes, which the ladder's sentences cite
lbexp run --multirun experiment=authors_factorial 'seed=range(0,100)' --store "$S" -q
lbexp report factorial --store "$S" --out "$OUT/factorial"
lbexp report ladder --select 10 --store "$S" --out "$OUT/ladder"
mkdir -p "$OUT/power"
for m in e_rms ferr_rms u_paper; do
  lbexp power --study authors_ladder --where-a variant=ladder_r0_dnn --where-b variant=ladder_r0_dropout --metric $m \
    --effect 10 --store "$S" > "$OUT/power/ladder_r0_$m.txt"
done
# the fair comparison (needs the tune extra: pip install '.[tune]'), and again with twice the budget
lbexp tune experiment=fair_table1 --store "$S" -q
lbexp report fair --store "$S" --out "$OUT/fair"
lbexp tune experiment=fair_table1 tune.trials=80 study=fair_table1_80 --store "$S" -q
lbexp report fair --study fair_table1_80 --store "$S" --out "$OUT/fair_80"
# the Lb-ResNet (issue 33): its claim, its code's choices, dropout on it
bash reports/resnet.sh "$S"
# noise, disturbances and the two-link arm
bash reports/stress.sh "$S"
# the composite Lb-DNN (issue 43): its claims over seeds, its code as it runs, every arm tuned
bash reports/composite.sh "$S"
python -c "import lbexp; print('NUMERICS_VERSION', lbexp.NUMERICS_VERSION)" > "$OUT/VERSION"
git rev-parse HEAD >> "$OUT/VERSION" 2>/dev/null || true
