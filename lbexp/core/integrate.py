"""Fixed-step explicit integrators for y' = F(t, y).

The closed loop is discontinuous (sgn(e), mask and gain switches), so its solutions are Filippov
solutions; fixed steps whose boundaries hold every switching instant are the honest choice.
"""

METHODS = ("euler", "rk4")
CODE = {name: i for i, name in enumerate(METHODS)}


def euler_step(F, t, y, dt):
    return y + dt * F(t, y)


def rk4_step(F, t, y, dt):
    k1 = F(t, y)
    k2 = F(t + 0.5 * dt, y + (0.5 * dt) * k1)
    k3 = F(t + 0.5 * dt, y + (0.5 * dt) * k2)
    k4 = F(t + dt, y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


STEP = {"euler": euler_step, "rk4": rk4_step}


# the most steps a run can count: the loops index steps with int64
MAX_STEPS = 2 ** 62


def steps_for(duration, dt, what):
    """duration / dt as an int, or ValueError naming `what` when it is not a whole number or more
    steps than a run can count (1e308 s is inf steps: round() raised OverflowError)."""
    q = duration / dt
    if not q <= MAX_STEPS:
        raise ValueError(f"{what} = {duration!r} is {q:.3g} solver steps (solver.dt = {dt!r}), more than a run "
                         f"can count ({MAX_STEPS:.3g})")
    n = round(q)
    if n < 1 or abs(q - n) > 1e-9 * max(1.0, q):
        raise ValueError(f"{what} = {duration!r} is not a whole number of solver steps (solver.dt = {dt!r})")
    return int(n)
