# Band-limited noise on the dynamics: std 1, 1 Hz low-pass cutoff (an Ornstein-Uhlenbeck process).
defaults: [disturbance_schema]
kind: band
amplitude: 1.0
# frequency: the schema's default (lbexp/config/schema.py), written there only
