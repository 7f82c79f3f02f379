# The paper's "Dropout DNN" configuration (Section V); NOTES.md fixes what the paper leaves open.
defaults:
  - lbexp_schema
  - plant: paper
  - network: paper
  - dropout: paper
  - gains: switched
  - projection: ball
  - solver: rk4
  - runner: local
  - optional experiment: null
  - _self_

seed: 0
horizon: 10.0
