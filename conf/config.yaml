# The paper's "Dropout DNN" configuration (Section V); NOTES.md fixes what the paper leaves open.
defaults:
  - lbexp_schema
  - _self_
  - plant: paper
  - network: paper
  - dropout: paper
  - gains: switched
  - projection: ball
  - solver: rk4
  - runner: local
  - optional variant: null
  - optional experiment: null

seed: 0
horizon: 10.0
