# @package _global_
# The attribution ladder (docs/authors-code.md): from the authors' code as it runs (rung 0, the
# variants authors_dnn and authors_dropout) to lbexp's defaults (rung 10: variant=dnn and
# variant=dropout, the same run ids as paper_table1's), one change per rung, both arms per rung;
# rung 11 goes one step beyond (the dropout arm without its gain switch). Variant files
# ladder_rN_dnn, ladder_rN_dropout; each says what its rung changes.
#   lbexp run --multirun experiment=authors_ladder 'seed=range(0,100)' && lbexp report ladder --select 10
study: authors_ladder
hydra:
  sweeper:
    params:
      variant: ladder_r0_dnn,ladder_r0_dropout,ladder_r1_dnn,ladder_r1_dropout,ladder_r2_dnn,ladder_r2_dropout,ladder_r3_dnn,ladder_r3_dropout,ladder_r4_dnn,ladder_r4_dropout,ladder_r5_dnn,ladder_r5_dropout,ladder_r6_dnn,ladder_r6_dropout,ladder_r7_dnn,ladder_r7_dropout,ladder_r8_dnn,ladder_r8_dropout,ladder_r9_dnn,ladder_r9_dropout,ladder_r10_dnn,ladder_r10_dropout,ladder_r11_dnn,ladder_r11_dropout
