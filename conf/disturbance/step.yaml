# A step d = 1 for t >= 5 s, on the dynamics where u enters.
defaults: [disturbance_schema]
kind: step
amplitude: 1.0
start: 5.0
