# The paper's dropout rows: Gamma = 100 I while t < 2 s, then 40 I.
defaults: [gains_schema]
ke: 10.5
ks: 1.5
gamma: [100.0, 40.0]
gamma_switch: [2.0]
