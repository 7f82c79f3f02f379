# The paper's "Dropout DNN" configuration (Section V); docs/paper.md says what lbexp chooses where the paper is silent.
defaults:
  - lbexp_schema
  - _self_
  - plant: paper
  - network: paper
  - dropout: paper
  - gains: switched
  - projection: ball
  - disturbance: none
  - solver: rk4
  - runner: local
  - optional variant: null
  - optional experiment: null
  - optional shape: null           # network depth and width by name, over an experiment's (composite_arch)
  - optional departure: null       # a rung from the composite paper's setup to its code's (composite_ladder)

# seed, horizon and every key the groups leave: the schema's defaults (lbexp/config/schema.py)
