#!/usr/bin/env bash
# The composite Lb-DNN findings (docs/findings.md, "The composite Lb-DNN's claims"; docs/composite.md): the
# paper's setup at 100 seeds with noise on every arm, the code's setup as it runs, the step-size study behind
# composite_main's dt, every arm tuned with the same budget; writes reports/findings/composite/. About 15 to 30
# minutes on 2 cores. The code's own 100-step traces under Octave come from tests/data/composite/make_traces.py.
#   bash reports/composite.sh [STORE]      (default store: runs/)
set -euo pipefail
S=${1:-runs}
OUT=reports/findings/composite
mkdir -p "$OUT"
lbexp run --multirun experiment=composite_main 'seed=range(0,100)' --store "$S" -q
# Table II's six architectures, both laws, 20 seeds (the 10 x 10 composite arm: about a minute a run)
lbexp run --multirun experiment=composite_arch 'seed=range(0,20)' --store "$S" -q
lbexp report composite --arch-study composite_arch --store "$S" --out "$OUT/main"
# the code's setup (10 x 10, its k_f, x(0), drift and update order, no noise, no projection): 20 seeds, its Gamma
# of 1062^2 entries costs about 30 s a run
lbexp run --multirun experiment=composite_authors 'seed=range(0,20)' --store "$S" -q
lbexp report composite --study composite_authors --store "$S" --out "$OUT/authors"
# from the paper's text to the code's setup, one departure at a time (conf/departure), 20 seeds each
lbexp run --multirun experiment=composite_ladder 'seed=range(0,20)' --store "$S" -q
mkdir -p "$OUT/ladder"
for d in d0 d1 d2 d3 d4 d5 d6 d7; do
  lbexp compare --study composite_ladder_$d --study composite_ladder_$d --where-a variant=comp_traditional \
    --where-b variant=comp_composite --metric e_rms_steady --metric ferr_rms_steady --metric testset_ferr \
    --metric u_rms --store "$S" > "$OUT/ladder/$d.txt"
done
lbexp compare --study composite_authors --study composite_authors --where-a variant=comp_traditional \
  --where-b variant=comp_composite --metric e_rms_steady --metric ferr_rms_steady --metric testset_ferr \
  --metric u_rms --store "$S" > "$OUT/ladder/d8_authors.txt"
for v in comp_composite comp_traditional comp_observer; do
  lbexp converge experiment=composite_main variant=$v solver.dt=0.01 --seeds 20 --store "$S" -q > "$OUT/converge_$v.md"
done
# the reviewers' request: every arm tuned alone with the same budget (needs the tune extra: pip install '.[tune]')
lbexp tune experiment=composite_fair --store "$S" -q
lbexp report fair --study composite_fair --store "$S" --out "$OUT/fair"
python -c "import lbexp; print('NUMERICS_VERSION', lbexp.NUMERICS_VERSION)" > "$OUT/VERSION"
git rev-parse HEAD >> "$OUT/VERSION" 2>/dev/null || true
