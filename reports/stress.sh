#!/usr/bin/env bash
# Regenerates the stress and extension findings of docs/findings.md ("Under noise, disturbance and
# a second-order plant") into reports/findings/stress/ (about 12 minutes on 2 cores).
#   bash reports/stress.sh [STORE]      (default store: runs/)
set -euo pipefail
S=${1:-runs}
OUT=reports/findings/stress
mkdir -p "$OUT"
lbexp run --multirun experiment=ablate_noise 'seed=range(0,30)' --store "$S" -q
lbexp run --multirun experiment=ablate_disturbance 'seed=range(0,30)' --store "$S" -q
lbexp run --multirun experiment=two_link_table1 'seed=range(0,30)' --store "$S" -q
g() { lbexp report grid --store "$S" --out "$OUT" "$@"; }
for m in e_rms ferr_rms offtraj_rms u_paper; do
  g --study ablate_noise --x disturbance.noise_std --y variant --metric $m
  g --study ablate_disturbance --x disturbance.kind --y variant --metric $m
done
# dropout against no dropout, paired by seed, at each noise level and each disturbance
for lvl in 0.0 0.01 0.03 0.1 0.3; do
  lbexp compare --study ablate_noise --study ablate_noise --where disturbance.noise_std=$lvl \
    --where-a variant=dnn --where-b variant=dropout --store "$S" > "$OUT/noise_$lvl.txt"
done
for k in none constant step sine white band; do
  lbexp compare --study ablate_disturbance --study ablate_disturbance --where disturbance.kind=$k \
    --where-a variant=dnn --where-b variant=dropout --store "$S" > "$OUT/disturbance_$k.txt"
done
for b in arm_dropout arm_frozen arm_feedback; do
  lbexp compare --study two_link_table1 --study two_link_table1 --where-a variant=arm_dnn --where-b variant=$b \
    --store "$S" > "$OUT/two_link_arm_dnn_vs_$b.txt"
done
lbexp query "select variant, count(*) as runs, count(*) filter (where status = 'ok') as ok, median(e_rms) as e_rms, median(e_rms_steady) as e_rms_steady, median(ferr_rms) as ferr_rms, median(u_paper) as u_paper, median(offtraj_rms) as offtraj_rms, median(theta_moved) as theta_moved from runs_labelled where study = 'two_link_table1' group by 1 order by 1" \
  --store "$S" > "$OUT/two_link_medians.txt"
python -c "import lbexp; print('NUMERICS_VERSION', lbexp.NUMERICS_VERSION)" > "$OUT/VERSION"
git rev-parse HEAD >> "$OUT/VERSION" 2>/dev/null || true
