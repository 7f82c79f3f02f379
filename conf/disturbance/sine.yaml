# A sine d = sin(2 pi t): amplitude 1, 1 Hz, on the dynamics where u enters.
defaults: [disturbance_schema]
kind: sine
amplitude: 1.0
# frequency: the schema's default (lbexp/config/schema.py), written there only
