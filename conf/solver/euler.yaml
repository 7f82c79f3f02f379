defaults: [solver_schema]
method: euler
# dt: the schema's default (lbexp/config/schema.py), written there only
