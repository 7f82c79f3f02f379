# 7 hidden tanh layers of 10, input augmented with 1: 4*10 + 6*100 + 10*3 = 670 weights.
defaults: [network_schema]
# these values are the schema's defaults (lbexp/config/schema.py), written there and only there
