# The paper's baseline row: Gamma = 100 I for the whole run.
defaults: [gains_schema]
gamma: [100.0]
gamma_switch: []
# ke, ks: the schema's defaults (lbexp/config/schema.py), written there only
