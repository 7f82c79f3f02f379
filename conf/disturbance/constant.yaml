# A constant disturbance d = 1 on the dynamics, where u enters (docs/configuration.md).
defaults: [disturbance_schema]
kind: constant
amplitude: 1.0
