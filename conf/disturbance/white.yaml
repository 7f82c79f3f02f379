# White noise of intensity 1 on the dynamics, stepped as Euler-Maruyama.
defaults: [disturbance_schema]
kind: white
amplitude: 1.0
