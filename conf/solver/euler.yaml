defaults: [solver_schema]
method: euler
dt: 1.0e-4
