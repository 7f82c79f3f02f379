defaults: [solver_schema]
method: rk4
dt: 1.0e-4
