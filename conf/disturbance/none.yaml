# No disturbance: the plant as the paper has it (the default).
defaults: [disturbance_schema]
kind: none
