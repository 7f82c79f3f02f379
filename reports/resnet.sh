#!/usr/bin/env bash
# The Lb-ResNet findings (docs/findings.md, "The Lb-ResNet's claim"): its comparison at 100 seeds,
# what its code's gradient and step do, dropout on it; writes reports/findings/resnet/. A few minutes on
# 2 cores. The code's own runs under Octave (octave_runs.csv) come from tests/data/resnet/code_runs.py.
#   bash reports/resnet.sh [STORE]      (default store: runs/)
set -euo pipefail
S=${1:-runs}
OUT=reports/findings
mkdir -p "$OUT/resnet"
lbexp run --multirun experiment=resnet_main 'seed=range(0,100)' --store "$S" -q
lbexp report resnet --store "$S" --out "$OUT/resnet"
lbexp run --multirun experiment=resnet_attribution 'seed=range(0,100)' --store "$S" -q
lbexp run --multirun experiment=resnet_dropout 'seed=range(0,100)' --store "$S" -q
for pair in "resnet_chain resnet_res" "resnet_res resnet_res_grad" "resnet_chain resnet_chain_grad" \
            "resnet_chain_grad resnet_res_grad" "resnet_res_grad resnet_res_step" "resnet_chain_step resnet_res_step"; do
  set -- $pair
  lbexp compare --study resnet_attribution --study resnet_attribution --where-a variant=$1 --where-b variant=$2 --store "$S" > "$OUT/resnet/attribution_$1_vs_$2.txt"
done
for v in res chain; do
  lbexp compare --study resnet_dropout --study resnet_dropout --where-a variant=resnet_$v --where-b variant=resnet_${v}_dropout --store "$S" \
    > "$OUT/resnet/dropout_$v.txt"
done
lbexp query "select study, variant, count(*) as runs, count(*) filter (where status = 'diverged') as diverged, median(e_rms) filter (where status = 'ok') as e_rms_ok, median(learn_layers) as learn_layers, median(theta_moved) as theta_moved from runs_labelled where study like 'resnet_%' group by 1, 2 order by 1, 2" \
  --store "$S" > "$OUT/resnet/outcomes.txt"
# the selection's lottery: x(0) moved by a few ulps (each entry times 1 + 2^-50), the same draws
X0=$(python -c "from lbexp.core.plants import resnet10 as r; print('[' + ','.join(repr(v * (1 + 2 ** -50)) for v in r.X0) + ']')")
lbexp run --multirun 'variant=resnet_res,resnet_chain' "plant.x0=$X0" 'seed=range(0,100)' study=resnet_x0_ulp --store "$S" -q
C="e_rms * e_rms + 0.01 * u_rms * u_rms"
lbexp query "select study, variant, count(*) filter (where status = 'ok') as finished, arg_min(seed, $C) filter (where status = 'ok') as kept_seed, arg_min(e_rms, $C) filter (where status = 'ok') as kept_e_rms, arg_min(ferr_rms, $C) filter (where status = 'ok') as kept_ferr_rms, string_agg(seed::varchar, ' ' order by seed) filter (where status = 'ok') as finished_seeds from runs_labelled where study in ('resnet_main', 'resnet_x0_ulp') and variant in ('resnet_res', 'resnet_chain') group by 1, 2 order by 1, 2" \
  --store "$S" > "$OUT/resnet/lottery.txt"
python -c "import lbexp; print('NUMERICS_VERSION', lbexp.NUMERICS_VERSION)" > "$OUT/resnet/VERSION"
git rev-parse HEAD >> "$OUT/resnet/VERSION" 2>/dev/null || true
