"""What a run will cost before it starts: steps, seconds, memory, the kernel's compilation.

Used to refuse, before anything is written, what would not fit in memory, and to ask for
--yes before what would run for hours (usually a mistyped solver.dt or network.depth). The
constants are estimates fitted on this project's benchmark machines (2-3.5 GHz x86 cores;
benchmarks/README.md): good to a factor of two, which is all a refusal needs.
"""

import math
from functools import lru_cache

from ..errors import UserError

# one evaluation of the closed loop, per weight: the paper network's 670 weights take about 1.1 us
SECONDS_PER_WEIGHT_EVAL = 1.6e-9
# compiling a generated network pass takes about c MiB a line above an interpreter's d MiB
# (fitted at depth 7 to 56, width 10: 434 to 3227 lines; its time: codegen.compile_seconds)
COMPILE_MIB_PER_LINE, BASE_MIB = 0.14, 150.0
WEIGHT_COPIES = 5           # theta_hat(0), theta_hat, an RK4 stage's, dtheta and the RK4 sum

# the runner.* limits --yes lets a command go past, and what each bounds: the commands' --yes help
# is made from this table (yes_help), so a new limit cannot be left out of it
YES_LIMITS = {"max_jobs": "a grid's jobs", "max_steps": "a run's solver steps", "max_sweep_steps": "a sweep's steps",
              "max_compile_s": "a network pass's estimated compilation"}


def yes_help(grid=True):
    """--yes's help text; grid=False for a command that expands no grid (runner.max_jobs)."""
    keys = [k for k in YES_LIMITS if grid or k != "max_jobs"]
    return "Go past " + ", ".join(f"runner.{k} ({YES_LIMITS[k]})" for k in keys) + "."


def steps(cfg):
    return round(cfg.horizon / cfg.solver.dt)


def _sizes(cfg, plant):
    from ..core import network
    net = cfg.network
    return tuple(network.layer_sizes(plant.n, plant.m, net.depth, net.width, net.bias))


def weights(cfg, plant):
    """The weights of one block, P = sum_j L_j L_{j+1}, from the layer sizes' formula in Python
    integers: a cost is asked before the config is known to be sane, and network.depth=9999999999
    would build a tuple of 10^10 sizes, a width of 300 digits overflow numpy's int64."""
    net = cfg.network
    n_in, d, w = plant.n + (1 if net.bias else 0), int(net.depth), int(net.width)
    return n_in * plant.m if d == 0 else n_in * w + (d - 1) * w * w + w * plant.m


def run_seconds(cfg, plant):
    """Estimated seconds of the simulation loop of `cfg` for `plant` (a Plant: its n and m)."""
    evals = 4 if cfg.solver.method == "rk4" else 1
    return steps(cfg) * evals * weights(cfg, plant) * cfg.network.blocks * SECONDS_PER_WEIGHT_EVAL


@lru_cache(maxsize=64)
def code_lines(sizes, code=0):
    """Lines of the generated network pass (written once per shape: validation and the time check
    both ask)."""
    from ..core.compiled import codegen
    return codegen.source(sizes, code).count("\n")


def memory_bytes(cfg, plant):
    """(bytes, what dominates as a config key): weights, masks, trajectory, and the compiler's
    memory for the network pass (as if not cached)."""
    P = weights(cfg, plant)
    # an integer beyond a float's range (a width of 300 digits squared) is infinitely many bytes
    weight_bytes = WEIGHT_COPIES * 8 * P * cfg.network.blocks
    weight_bytes = float(weight_bytes) if weight_bytes < 1e308 else math.inf
    d = cfg.dropout
    periods = 0 if d.period is None else min(d.until, cfg.horizon) / d.period
    masks = 8 * (periods + 1) * cfg.network.depth * cfg.network.blocks * cfg.network.width
    samples = cfg.horizon / cfg.record.interval + 1
    traj = 8 * samples * (2 * plant.n + 4 * plant.m + 3)
    # theta_hat's snapshots (at most 101: closed_loop.SNAP_INTERVALS + 1) hold every block's weights
    snapshots = _bytes(8 * 101 * P * int(cfg.network.blocks))
    # the evaluation points, their f and Phi_hat and the network's layers for all of them at once
    points = _bytes(8 * (int(cfg.offtraj.points) + int(cfg.testset.points)) * (3 * plant.n + 2 * max(1, int(cfg.network.width))))
    width = cfg.network.width
    # the pass's text grows with depth for narrow layers; wide ones loop (no faster growth)
    # (the pass is generated only for a shape that could fit: its text grows with the depth)
    lines = code_lines(_sizes(cfg, plant)) if P < 1e8 and cfg.network.depth <= 10_000 else 0
    compiler = (BASE_MIB + COMPILE_MIB_PER_LINE * lines) * 2 ** 20
    parts = {"network.width" if width > cfg.network.depth else "network.depth": weight_bytes + masks + compiler,
             "record.interval": traj, "network.blocks": snapshots if cfg.network.blocks > 1 else 0.0,
             "offtraj.points" if cfg.offtraj.points >= cfg.testset.points else "testset.points": points}
    if cfg.network.blocks == 1:
        parts["network.width" if width > cfg.network.depth else "network.depth"] += snapshots
    key = max(parts, key=parts.get)
    return sum(parts.values()), key


def _bytes(b):
    """A count of bytes in Python integers as a float: beyond a float's range, infinitely many."""
    return float(b) if b < 1e308 else math.inf


def available_bytes():
    import psutil
    return psutil.virtual_memory().available


def human_bytes(b):
    if not math.isfinite(b):
        return "over 1e308 B"
    for unit, s in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20)):
        if b >= s:
            return f"{b / s:.1f} {unit}" if b / s < 1e6 else f"{b / s:.3g} {unit}"
    return f"{b:.0f} B"


def human_seconds(seconds):
    for unit, s in (("days", 86400), ("hours", 3600), ("minutes", 60)):
        if seconds >= s:
            return f"{seconds / s:.1f} {unit}"
    return f"{seconds:.0f} s"


def check_memory(cfg, plant):
    """UserError naming the key when one run of `cfg` would not fit in this machine's memory."""
    need, key = memory_bytes(cfg, plant)
    have = available_bytes()
    if need > have:
        raise UserError(f"a run needs about {human_bytes(need)} of memory (network weights and their snapshots, "
                        f"masks, trajectory, evaluation points and the kernel's compilation), more than the "
                        f"{human_bytes(have)} available here", key)


def check_time(cfgs, plant_of, limits, yes):
    """A run of more than runner.max_steps steps, a sweep of more than runner.max_sweep_steps,
    or a network pass whose compilation would take more than runner.max_compile_s, states its
    estimated time and needs --yes. plant_of(cfg): the config's Plant."""
    if yes or not cfgs:
        return
    counts = [steps(c) for c in cfgs]
    i = max(range(len(cfgs)), key=counts.__getitem__)
    if counts[i] > limits.max_steps:
        raise UserError(f"{counts[i]:.3g} steps (horizon / solver.dt) is more than runner.max_steps = "
                        f"{limits.max_steps:.3g}; estimated {human_seconds(run_seconds(cfgs[i], plant_of(cfgs[i])))} "
                        "on one core: pass --yes to run it", "solver.dt")
    if sum(counts) > limits.max_sweep_steps:
        total = sum(run_seconds(c, plant_of(c)) for c in cfgs)
        raise UserError(f"the sweep's {len(cfgs)} runs take {sum(counts):.3g} steps, more than "
                        f"runner.max_sweep_steps = {limits.max_sweep_steps:.3g}; estimated {human_seconds(total)} "
                        "on one core: pass --yes to run it", "runner.max_sweep_steps")
    from ..core.compiled.codegen import compile_seconds
    shapes = {(_sizes(c, plant_of(c)), c.network.activation): c for c in cfgs}
    for (sizes, _), c in shapes.items():
        secs = compile_seconds(code_lines(sizes))
        if secs > limits.max_compile_s:
            raise UserError(f"compiling the kernel for {len(sizes) - 2} hidden layers of {c.network.width} "
                            f"would take about {human_seconds(secs)} (more than runner.max_compile_s = "
                            f"{limits.max_compile_s:g} s): pass --yes to compile it", "network.depth")
