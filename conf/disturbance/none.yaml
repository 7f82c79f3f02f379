# No disturbance: the plant as the paper has it (the default).
defaults: [disturbance_schema]
# these values are the schema's defaults (lbexp/config/schema.py), written there and only there
