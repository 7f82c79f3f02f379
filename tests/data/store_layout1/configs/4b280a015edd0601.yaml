dropout:
  keep: 3
  period: 0.02
  until: 0.1
eval:
  points: 50
  radius: 1.0
gains:
  gamma:
  - 100.0
  - 40.0
  gamma_switch:
  - 0.1
  ke: 10.5
  ks: 1.5
horizon: 0.2
metrics:
  paper_dt: 0.01
  transient_end: 0.1
network:
  activation: tanh
  bias: true
  depth: 7
  init: normal
  init_file: null
  init_std: 3.1622776601683795
  width: 10
plant:
  name: paper
  target: null
  x0: null
projection:
  kind: ball
  margin: 2.0
  theta_bar: null
record:
  interval: 0.01
runner:
  address: null
  executor: process
  max_jobs: 5000
  workers: 2
seed: 0
solver:
  backend: kernel
  dt: 0.001
  max_state: 1000000.0
  method: rk4
study: alpha
variant: dropout
