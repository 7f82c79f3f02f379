# The paper's dropout rows: Gamma = 100 I while t < 2 s, then 40 I.
defaults: [gains_schema]
# these values are the schema's defaults (lbexp/config/schema.py), written there and only there
