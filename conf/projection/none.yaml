defaults: [projection_schema]
kind: none
margin: null
# theta_bar: the schema's default (lbexp/config/schema.py), written there only
