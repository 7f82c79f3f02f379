# Masks switch every 0.1 s while t < 2 s; 5 of 10 neurons kept per hidden layer (not stated in the paper).
defaults: [dropout_schema]
# these values are the schema's defaults (lbexp/config/schema.py), written there and only there
