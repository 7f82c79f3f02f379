defaults: [solver_schema]
# these values are the schema's defaults (lbexp/config/schema.py), written there and only there
