# The paper's baseline row: Gamma = 100 I for the whole run.
defaults: [gains_schema]
ke: 10.5
ks: 1.5
gamma: [100.0]
gamma_switch: []
