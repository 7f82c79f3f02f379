# A plant whose f raises inside the compiled kernel: a planted failure for the runner tests.
defaults: [plant_schema]
name: custom
target: tests.user_plants:raising
