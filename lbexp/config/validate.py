"""Checks on a composed config that types alone cannot express; each names its key.

Everything here runs before anything is written: a bad value never reaches a worker or the store.
"""

import importlib.util

from ..core import integrate, network, resnet
from ..errors import UserError
from . import cost
from .checks import choice, finite, steps
from .inputs import init_blocks, load_init_file, load_masks_file
from .law import check_law
from .limits import cap_bytes
from .plant import check_disturbance, check_order, plant_of

LABEL_MAX = 200            # characters of a study, variant or tag key


def escaped(text):
    """`text` as an error line may echo it: control characters (and any other non-ASCII) escaped."""
    return text.encode("unicode_escape").decode()


def _cut(value):
    return value if len(value) <= 60 else value[:60] + "..."


def check_text(key, value, what=None):
    """Free text (a tag value, a note; `what` names it in the message): anything printable, since
    control characters would reach the terminal."""
    if any(ord(c) < 32 or ord(c) == 127 or 0x80 <= ord(c) < 0xA0 for c in value):
        raise UserError(f"{f'a {what} ' if what else ''}must not contain control characters, got "
                        f"{escaped(_cut(value))!r}", key)


def check_label(key, value, what="label"):
    """A study, variant, tune.name or tag key becomes part of file names (STORE/tune/fair-STUDY.json,
    report stems) and column names: refused with one line unless it is safe as a file name."""
    if not isinstance(value, str) or not value:
        raise UserError(f"a {what} must be a non-empty text, got {value!r}", key)
    if len(value) > LABEL_MAX:
        raise UserError(f"a {what} has at most {LABEL_MAX} characters, got {len(value)}", key)
    check_text(key, value, what)
    if "/" in value or "\\" in value or ".." in value:
        raise UserError(f"a {what} names files: it must not contain '/', '\\' or '..', got {_cut(value)!r}", key)


SEED_MAX = 2 ** 63 - 1     # the store's seed column is int64


def check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise UserError(f"must be an integer from 0 to 2^63 - 1 = {SEED_MAX}, got {seed!r}", "seed")


def check_seed_of(cfg):
    """Every check that depends on the seed: a sweep runs it for each seed of a grid point, whose other
    keys validate() checked once (the seed is the only key a grid point's configs differ in)."""
    check_seed(cfg.seed)
    if cfg.network.init == "authors" and cfg.seed >= 2 ** 32:
        raise UserError(f"must be below 2^32 with network.init=authors (MATLAB's rng(seed)), got {cfg.seed}", "seed")


# keys whose checks read nothing else: an edit of these alone (a sweep's seed for each run, a
# study's labels) runs their checks, where any other change runs validate() whole
ALONE = {"seed": check_seed_of, "study": lambda cfg: check_label("study", cfg.study),
         "variant": lambda cfg: check_label("variant", cfg.variant)}


def check_edit(cfg, keys):
    """Validate `cfg`, an edit of a valid config at the dotted `keys` (resolved.edit): their own
    checks where every key is in ALONE, else validate() whole."""
    if set(keys) <= set(ALONE):
        for key in keys:
            ALONE[key](cfg)
    else:
        validate(cfg)


def _check_init_file(net):
    """network.init_file gives theta_hat(0) whole: a key of the draw it replaces changes nothing."""
    from .schema import NetworkConfig
    if net.init_file is None:
        return
    for key in ("init", "init_std", "init_low", "init_high"):
        if getattr(net, key) != getattr(NetworkConfig, key):
            raise UserError("has no effect with network.init_file (the file gives theta_hat(0)); leave one out",
                            f"network.{key}")
    if not net.enabled:
        raise UserError("has no effect with network.enabled=false (no network)", "network.init_file")


def _check_init_bounds(cfg):
    net = cfg.network
    check_seed_of(cfg)
    _check_init_file(net)
    lo, hi = net.init_low, net.init_high
    if lo is None and hi is None:
        return
    if net.init not in ("uniform", "authors"):
        raise UserError(f"only used with network.init=uniform or authors, not {net.init}",
                        "network.init_low" if lo is not None else "network.init_high")
    if (lo is None) != (hi is None):
        raise UserError("network.init_low and network.init_high go together",
                        "network.init_high" if hi is None else "network.init_low")
    finite("network.init_low", lo)
    finite("network.init_high", hi)
    if not hi > lo:
        raise UserError(f"must be > network.init_low = {lo}, got {hi}", "network.init_high")


def _check_policy(cfg):
    d, net = cfg.dropout, cfg.network
    policy, masks_file = d.policy, d.masks_file
    choice("dropout.policy", policy)
    if policy != "random" and d.period is None:
        raise UserError(f"{policy} has no effect with dropout=none (set dropout=paper)", "dropout.policy")
    if policy == "file":
        if masks_file is None:
            raise UserError("dropout.policy=file needs dropout.masks_file=PATH.npz", "dropout.masks_file")
        load_masks_file(masks_file, int(net.depth) * int(net.blocks), int(net.width), cap=cap_bytes(cfg))
    elif masks_file is not None:
        raise UserError(f"only used with dropout.policy=file, not {policy}", "dropout.masks_file")
    if policy == "authors" and d.period is not None:
        steps("dropout.period", d.period, cfg.solver.dt)
        if integrate.steps_for(d.period, cfg.solver.dt, "dropout.period") < 2:
            raise UserError("dropout.policy=authors needs a cycle of at least 2 steps (one mask step, then zeros)",
                            "dropout.period")
    if not net.enabled and d.period is not None:
        raise UserError("has no effect without a network (network.enabled=false): set dropout=none", "dropout.period")
    if cfg.deviation.dphi_point and net.depth < 2:
        raise UserError("needs network.depth >= 2 (it moves the slope point of hidden layers 2..k)",
                        "deviation.dphi_point")


def _check_arch(net, plant):
    """network.arch and network.blocks: a composed network's blocks map R^n to R^n."""
    choice("network.arch", net.arch)
    if net.blocks < 1:
        raise UserError(f"must be >= 1, got {net.blocks}", "network.blocks")
    if net.arch == "dense" and net.blocks != 1:
        raise UserError(f"has no effect with network.arch=dense (one network); choose one of {', '.join(resnet.ARCHS[1:])} "
                        f"or leave it 1, got {net.blocks}", "network.blocks")
    if net.arch != "dense" and plant.n != plant.m:
        raise UserError(f"{net.arch} composes blocks from R^n to R^n, but plant {plant.name} gives the network "
                        f"{plant.n} inputs and takes {plant.m} outputs: use network.arch=dense", "network.arch")


def check_tune(t):
    """The tune.* settings (`lbexp tune`, experiment=fair_table1); the objectives' metric names and
    the search space are the study's to check (studies/search.py), which knows the metrics."""
    if t.name is not None:
        check_label("tune.name", t.name, "study name")
    for k in ("trials", "seeds", "heldout", "heartbeat"):
        if getattr(t, k) < 1:
            raise UserError(f"must be >= 1, got {getattr(t, k)}", f"tune.{k}")
    if t.seed_base < t.heldout:
        raise UserError(f"the tuning seeds {t.seed_base}.. must not overlap the held-out seeds "
                        f"0..{t.heldout - 1} (raise tune.seed_base or lower tune.heldout)", "tune.seed_base")
    if t.timeout is not None and not t.timeout > 0:
        raise UserError(f"must be > 0 seconds, got {t.timeout}", "tune.timeout")
    choice("tune.statistic", t.statistic)
    twice = sorted({m for m in t.objectives if t.objectives.count(m) > 1})
    if twice:
        raise UserError(f"names {', '.join(twice)} more than once (each objective once)", "tune.objectives")


def validate(cfg):
    """Raise UserError(key) on the first value of a resolved config that makes no run (an unknown
    or missing key is refused as the config is resolved: config/resolved.py): one check a group,
    in this order (the first error a config has is the one it is told). Returns the Plant."""
    check_seed(cfg.seed)
    for key in ("study", "variant"):
        check_label(key, getattr(cfg, key))
    check_tune(cfg.tune)
    finite("horizon", cfg.horizon, 0)
    plant = _check_plant(cfg)
    _check_network(cfg, plant)
    _check_dropout(cfg)
    _check_gains(cfg.gains)
    check_law(cfg, plant)
    _check_projection(cfg.projection)
    _check_solver(cfg)
    _check_offtraj(cfg.offtraj)
    _check_runner(cfg)
    cost.check_memory(cfg, plant)
    net = cfg.network
    if net.init_file is not None:
        sizes = network.layer_sizes(plant.n, plant.m, net.depth, net.width, net.bias)
        load_init_file(net.init_file, sizes, cap=cap_bytes(cfg), blocks=init_blocks(net))
    return plant


def _check_plant(cfg):
    """plant.* and the checks that depend on the plant (order, disturbance.*); the Plant."""
    plant = plant_of(cfg)
    if cfg.plant.x0 is not None:
        if len(cfg.plant.x0) != plant.n:
            raise UserError(f"needs {plant.n} values for plant {cfg.plant.name}, got {len(cfg.plant.x0)}", "plant.x0")
        for v in cfg.plant.x0:
            finite("plant.x0", v)
    check_order(cfg, plant)
    check_disturbance(cfg, plant)
    return plant


def _check_network(cfg, plant):
    net = cfg.network
    for key in ("depth", "width"):
        if getattr(net, key) < 1:
            raise UserError(f"must be >= 1, got {getattr(net, key)}", f"network.{key}")
    _check_arch(net, plant)
    choice("network.activation", net.activation)
    choice("network.init", net.init)
    finite("network.init_std", net.init_std, 0)
    _check_init_bounds(cfg)


def _check_dropout(cfg):
    d, net = cfg.dropout, cfg.network
    _check_policy(cfg)
    if d.period is None:
        for key in ("keep", "until"):
            if getattr(d, key) is not None:
                raise UserError("has no effect with dropout=none (set dropout=paper)", f"dropout.{key}")
    elif d.keep is None and d.until is None:
        raise UserError("has no effect with dropout=none (set dropout=paper)", "dropout.period")
    else:
        finite("dropout.period", d.period, 0)
        if d.keep is None or d.until is None:
            raise UserError("dropout.period, dropout.keep and dropout.until go together; dropout=none leaves them null "
                            "(use dropout=paper)", "dropout.keep" if d.keep is None else "dropout.until")
        if not 1 <= d.keep <= net.width:
            raise UserError(f"must be between 1 and network.width = {net.width}, got {d.keep!r}", "dropout.keep")
        finite("dropout.until", d.until, 0, allow_inf=True)


def _check_gains(g):
    finite("gains.ke", g.ke, 0)
    finite("gains.ks", g.ks, 0, strict=False)
    if not g.gamma:
        raise UserError("needs at least one value", "gains.gamma")
    for v in g.gamma:
        finite("gains.gamma", v, 0, strict=False)       # 0: the frozen baseline, theta_hat stays theta_hat(0)
    if len(g.gamma_switch) != len(g.gamma) - 1:
        raise UserError(f"needs len(gains.gamma) - 1 = {len(g.gamma) - 1} switch times, got {len(g.gamma_switch)}",
                        "gains.gamma_switch")
    prev = 0.0
    for v in g.gamma_switch:
        finite("gains.gamma_switch", v, prev)
        prev = v


def _check_projection(pr):
    choice("projection.kind", pr.kind)
    if pr.kind != "sigma" and pr.sigma is not None:
        raise UserError(f"only used with projection.kind=sigma (use projection=sigma), not {pr.kind}", "projection.sigma")
    if pr.kind in ("none", "sigma"):
        for key in ("theta_bar", "margin"):
            if getattr(pr, key) is not None:
                raise UserError(f"has no effect with projection.kind={pr.kind} (there is no ball; use "
                                f"projection={pr.kind})", f"projection.{key}")
        if pr.kind == "sigma":
            if pr.sigma is None:
                raise UserError("needs a value with projection.kind=sigma", "projection.sigma")
            finite("projection.sigma", pr.sigma, 0, strict=False)
    else:
        if pr.theta_bar is not None:
            finite("projection.theta_bar", pr.theta_bar, 0)
        elif pr.margin is None:
            raise UserError("needs a value when projection.theta_bar is null", "projection.margin")
        else:
            finite("projection.margin", pr.margin, 1.0, strict=False)


def _check_solver(cfg):
    """solver.*, record.*, metrics.* and every switching instant on a step boundary."""
    s, d, g = cfg.solver, cfg.dropout, cfg.gains
    choice("solver.method", s.method)
    choice("solver.backend", s.backend)
    choice("solver.batch", str(s.batch))
    finite("solver.dt", s.dt, 0)
    finite("solver.max_state", s.max_state, 0)
    finite("record.interval", cfg.record.interval, 0)
    finite("metrics.transient_end", cfg.metrics.transient_end, 0, strict=False)
    finite("metrics.paper_dt", cfg.metrics.paper_dt, 0)
    dt, horizon = s.dt, cfg.horizon
    if dt > horizon:
        raise UserError(f"must not exceed horizon = {horizon}, got {dt}", "solver.dt")
    # every switching instant on a step boundary
    steps("horizon", horizon, dt)
    steps("record.interval", cfg.record.interval, dt)
    if d.period is not None:
        steps("dropout.period", d.period, dt)
        if d.until < horizon:
            steps("dropout.until", d.until, dt)
    for v in g.gamma_switch:
        if v < horizon:
            steps("gains.gamma_switch", v, dt)
    # at or beyond the horizon the whole run is transient and the *_steady metrics are NaN, by
    # definition (docs/metrics.md): so they are for every run shorter than the default 2 s
    if 0 < cfg.metrics.transient_end < horizon:
        steps("metrics.transient_end", cfg.metrics.transient_end, dt)


def _check_offtraj(ot):
    if ot.points < 0:
        raise UserError(f"must be >= 0, got {ot.points}", "offtraj.points")
    finite("offtraj.radius", ot.radius, 0, strict=False)


def _check_runner(cfg):
    r = cfg.runner
    choice("runner.executor", r.executor)
    if r.executor == "dask" and importlib.util.find_spec("distributed") is None:
        raise UserError("dask is an optional extra: install it with pip install 'lbexp[dask]' (from a checkout: "
                        "pip install '.[dask]')", "runner.executor")
    if r.workers < 1:
        raise UserError(f"must be >= 1, got {r.workers}", "runner.workers")
    for key in ("max_jobs", "max_steps", "max_sweep_steps"):
        if getattr(r, key) < 1:
            raise UserError(f"must be >= 1, got {getattr(r, key)}", f"runner.{key}")
    finite("runner.max_compile_s", r.max_compile_s, 0)
    finite("runner.max_input_mb", r.max_input_mb, 0)
    finite("runner.max_gamma_mb", r.max_gamma_mb, 0)
    if cfg.plant.name != "custom" and cfg.plant.depends:
        raise UserError("only used with plant.name=custom", "plant.depends")
