# @package _global_
# The paper's comparison at forward Euler and RK4 over a range of steps, from the authors' Euler at
# 0.01 s down to 1e-4 s. Trajectories sampled every 0.01 s so that every step divides the interval.
study: ablate_solver
record:
  interval: 0.01
hydra:
  sweeper:
    params:
      variant: dnn,dropout
      solver: euler,rk4
      solver.dt: 0.01,0.005,0.002,0.001,0.0005,0.0002,0.0001
