# ||theta_hat|| <= theta_bar; theta_bar null means margin * ||theta_hat(0)||.
defaults: [projection_schema]
# these values are the schema's defaults (lbexp/config/schema.py), written there and only there
