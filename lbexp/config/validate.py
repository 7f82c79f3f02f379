"""Checks on a composed config that types alone cannot express; each names its key.

Everything here runs before anything is written: a bad value never reaches a worker or the store.
"""

import dataclasses
import math
import typing

from ..core import activations, dropout, integrate, network, plants
from ..errors import UserError
from . import cost
from .inputs import load_init_file, load_masks_file
from .schema import Config

INITS = ("normal", "uniform", "authors")
PROJECTIONS = ("ball", "none")
BACKENDS = ("kernel", "reference")
BATCH = ("auto", "1", "2", "4", "8")   # solver.batch: seeds advanced together (lbexp/core/compiled/batched.py)
EXECUTORS = ("process", "dask", "serial")


def _finite(key, v, lo=None, strict=True, allow_inf=False):
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) \
            or (math.isinf(v) and not allow_inf):
        raise UserError(f"must be a {'finite ' if not allow_inf else ''}number, got {v!r}", key)
    if lo is not None and (v <= lo if strict else v < lo):
        raise UserError(f"must be {'>' if strict else '>='} {lo}, got {v!r}", key)


def _choice(key, v, allowed):
    if v not in allowed:
        raise UserError(f"unknown value {v!r} (allowed: {', '.join(allowed)})", key)


def _steps(key, duration, dt):
    try:
        integrate.steps_for(duration, dt, key)
    except ValueError as exc:
        raise UserError(str(exc).split(" = ", 1)[1], key) from None


def plant_of(cfg):
    """The Plant a config names (built-in, or custom via plant.target = 'module:attr')."""
    p = cfg["plant"]
    if p["name"] == "custom":
        from .user_plant import load
        return load(p["target"])
    _choice("plant.name", p["name"], plants.BUILTIN + ("custom",))
    if p["target"] is not None:
        raise UserError("only used with plant.name=custom", "plant.target")
    dev = cfg.get("deviation") or {}
    for key, plant in DEVIATED_PLANT.items():
        if dev.get(key) and p["name"] != plant:
            raise UserError(f"applies to plant {plant} only, not {p['name']}", f"deviation.{key}")
    on = [key for key in DEVIATED_PLANT if dev.get(key)]
    return plants.get(p["name"], on[0] if on else None)


# the deviations that replace a plant function by the authors' (plants.DEVIATED), and the plant each applies to
DEVIATED_PLANT = {"xd5_dot": "five_state", "xd1_dot_sign": "second", "drift_without_minv": "two_link"}


def plant_resolver():
    """plant_of with a memory, for one sweep: each distinct plant (the keys plant_of reads) is
    resolved once however many configs name it, and handed to every step that needs it (the cost
    check, the preflight, a batch's Problems), so a custom plant's file is read and hashed once."""
    seen = {}

    def resolve(cfg):
        dev = cfg.get("deviation") or {}
        key = (cfg["plant"]["name"], cfg["plant"]["target"], tuple(k for k in DEVIATED_PLANT if dev.get(k)))
        if key not in seen:
            seen[key] = plant_of(cfg)
        return seen[key]
    return resolve


def _check_order(cfg, plant):
    """gains.alpha, the filtered error's gain, belongs to a second-order plant and to it only."""
    alpha = cfg["gains"]["alpha"]
    if plant.order == 2:
        if alpha is None:
            raise UserError(f"needs a value for the second-order plant {cfg['plant']['name']} (r = e_dot + alpha e)",
                            "gains.alpha")
        _finite("gains.alpha", alpha, 0)
    elif alpha is not None:
        raise UserError(f"only used with a second-order plant ({', '.join(plants.SECOND_ORDER)}), not "
                        f"{cfg['plant']['name']}", "gains.alpha")


def _check_disturbance(cfg, plant):
    """disturbance.*: each key checked against its kind; a value that would change nothing is refused."""
    from ..core.disturbance import KINDS
    d = cfg.get("disturbance") or {}
    if not d:
        return
    _choice("disturbance.kind", d["kind"], KINDS)
    _finite("disturbance.amplitude", d["amplitude"])
    if d["kind"] == "none" and d["amplitude"] != 0.0:
        raise UserError(f"has no effect with disturbance.kind=none (allowed kinds: {', '.join(KINDS[1:])})",
                        "disturbance.amplitude")
    if d["kind"] in ("white", "band") and d["amplitude"] < 0:
        raise UserError(f"must be >= 0 for disturbance.kind={d['kind']} (a standard deviation), got {d['amplitude']!r}",
                        "disturbance.amplitude")
    _finite("disturbance.start", d["start"], 0, strict=False)
    _finite("disturbance.frequency", d["frequency"], 0)
    if d["kind"] == "band" and 2.0 * math.pi * d["frequency"] * cfg["solver"]["dt"] > 1.0:
        raise UserError(f"the cutoff {d['frequency']:g} Hz is not resolved by solver.dt = {cfg['solver']['dt']:g} "
                        "(needs 2 pi frequency dt <= 1)", "disturbance.frequency")
    if d["noise_std"] is not None and d["noise_snr_db"] is not None:
        raise UserError("give disturbance.noise_std or disturbance.noise_snr_db, not both", "disturbance.noise_snr_db")
    if d["noise_std"] is not None:
        _finite("disturbance.noise_std", d["noise_std"], 0, strict=False)
    if d["noise_snr_db"] is not None:
        _finite("disturbance.noise_snr_db", d["noise_snr_db"])
    if d["u_max"] is not None:
        _finite("disturbance.u_max", d["u_max"], 0)
    _finite("disturbance.uncertainty", d["uncertainty"], 0, strict=False)
    if d["uncertainty"] >= 1:
        raise UserError(f"must be below 1 (a share: 0.1 is +-10 %), got {d['uncertainty']!r}", "disturbance.uncertainty")
    if d["uncertainty"] > 0 and not plant.nominal:
        raise UserError(f"plant {cfg['plant']['name']} has no parameters to perturb (a plant with them: "
                        f"{', '.join(n for n in plants.BUILTIN if plants.get(n).nominal)})", "disturbance.uncertainty")


def _check_keys(cfg, schema=Config, prefix=""):
    """A key the schema lacks (added with +key=...) would be hashed into the run_id and read by nothing."""
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    for k, v in cfg.items():
        if k not in hints:
            raise UserError(f"not a config key (keys here: {', '.join(names)})", prefix + k)
        if dataclasses.is_dataclass(hints[k]) and isinstance(v, dict):
            _check_keys(v, hints[k], f"{prefix}{k}.")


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


def _check_init_bounds(cfg):
    net = cfg["network"]
    if net["init"] == "authors" and cfg["seed"] >= 2 ** 32:
        raise UserError(f"must be below 2^32 with network.init=authors (MATLAB's rng(seed)), got {cfg['seed']}", "seed")
    lo, hi = net.get("init_low"), net.get("init_high")
    if lo is None and hi is None:
        return
    if net["init"] not in ("uniform", "authors"):
        raise UserError(f"only used with network.init=uniform or authors, not {net['init']}",
                        "network.init_low" if lo is not None else "network.init_high")
    if (lo is None) != (hi is None):
        raise UserError("network.init_low and network.init_high go together",
                        "network.init_high" if hi is None else "network.init_low")
    _finite("network.init_low", lo)
    _finite("network.init_high", hi)
    if not hi > lo:
        raise UserError(f"must be > network.init_low = {lo}, got {hi}", "network.init_high")


def _check_policy(cfg):
    d, net = cfg["dropout"], cfg["network"]
    policy, masks_file = d.get("policy", "random"), d.get("masks_file")
    _choice("dropout.policy", policy, dropout.POLICIES)
    if policy != "random" and d["period"] is None:
        raise UserError(f"{policy} has no effect with dropout=none (set dropout=paper)", "dropout.policy")
    if policy == "file":
        if masks_file is None:
            raise UserError("dropout.policy=file needs dropout.masks_file=PATH.npz", "dropout.masks_file")
        load_masks_file(masks_file, int(net["depth"]), int(net["width"]))
    elif masks_file is not None:
        raise UserError(f"only used with dropout.policy=file, not {policy}", "dropout.masks_file")
    if policy == "authors" and d["period"] is not None:
        _steps("dropout.period", d["period"], cfg["solver"]["dt"])
        if integrate.steps_for(d["period"], cfg["solver"]["dt"], "dropout.period") < 2:
            raise UserError("dropout.policy=authors needs a cycle of at least 2 steps (one mask step, then zeros)",
                            "dropout.period")
    if not net.get("enabled", True) and d["period"] is not None:
        raise UserError("has no effect without a network (network.enabled=false): set dropout=none", "dropout.period")
    dev = cfg.get("deviation") or {}
    if dev.get("dphi_point") and net["depth"] < 2:
        raise UserError("needs network.depth >= 2 (it moves the slope point of hidden layers 2..k)",
                        "deviation.dphi_point")


def validate(cfg):
    """Raise UserError(key) on the first value that makes no run."""
    _check_keys(cfg)
    check_seed(cfg["seed"])
    for key in ("study", "variant"):
        check_label(key, cfg[key])
    if cfg["tune"]["name"] is not None:
        check_label("tune.name", cfg["tune"]["name"], "study name")
    _finite("horizon", cfg["horizon"], 0)
    plant = plant_of(cfg)
    if cfg["plant"]["x0"] is not None:
        if len(cfg["plant"]["x0"]) != plant.n:
            raise UserError(f"needs {plant.n} values for plant {cfg['plant']['name']}, got {len(cfg['plant']['x0'])}", "plant.x0")
        for v in cfg["plant"]["x0"]:
            _finite("plant.x0", v)

    _check_order(cfg, plant)
    _check_disturbance(cfg, plant)

    net = cfg["network"]
    for key in ("depth", "width"):
        if net[key] < 1:
            raise UserError(f"must be >= 1, got {net[key]}", f"network.{key}")
    _choice("network.activation", net["activation"], activations.NAMES)
    _choice("network.init", net["init"], INITS)
    _finite("network.init_std", net["init_std"], 0)
    _check_init_bounds(cfg)

    d = cfg["dropout"]
    _check_policy(cfg)
    if d["period"] is None:
        for key in ("keep", "until"):
            if d[key] is not None:
                raise UserError("has no effect with dropout=none (set dropout=paper)", f"dropout.{key}")
    elif d["keep"] is None and d["until"] is None:
        raise UserError("has no effect with dropout=none (set dropout=paper)", "dropout.period")
    else:
        _finite("dropout.period", d["period"], 0)
        if d["keep"] is None or d["until"] is None:
            raise UserError("dropout.period, dropout.keep and dropout.until go together; dropout=none leaves them null "
                            "(use dropout=paper)", "dropout.keep" if d["keep"] is None else "dropout.until")
        if not 1 <= d["keep"] <= net["width"]:
            raise UserError(f"must be between 1 and network.width = {net['width']}, got {d['keep']!r}", "dropout.keep")
        _finite("dropout.until", d["until"], 0, allow_inf=True)

    g = cfg["gains"]
    _finite("gains.ke", g["ke"], 0)
    _finite("gains.ks", g["ks"], 0, strict=False)
    if not g["gamma"]:
        raise UserError("needs at least one value", "gains.gamma")
    for v in g["gamma"]:
        _finite("gains.gamma", v, 0, strict=False)       # 0: the frozen baseline, theta_hat stays theta_hat(0)
    if len(g["gamma_switch"]) != len(g["gamma"]) - 1:
        raise UserError(f"needs len(gains.gamma) - 1 = {len(g['gamma']) - 1} switch times, got {len(g['gamma_switch'])}",
                        "gains.gamma_switch")
    prev = 0.0
    for v in g["gamma_switch"]:
        _finite("gains.gamma_switch", v, prev)
        prev = v

    pr = cfg["projection"]
    _choice("projection.kind", pr["kind"], PROJECTIONS)
    if pr["kind"] == "none":
        for key in ("theta_bar", "margin"):
            if pr[key] is not None:
                raise UserError("has no effect with projection=none", f"projection.{key}")
    else:
        if pr["theta_bar"] is not None:
            _finite("projection.theta_bar", pr["theta_bar"], 0)
        elif pr["margin"] is None:
            raise UserError("needs a value when projection.theta_bar is null", "projection.margin")
        else:
            _finite("projection.margin", pr["margin"], 1.0, strict=False)

    s = cfg["solver"]
    _choice("solver.method", s["method"], integrate.METHODS)
    _choice("solver.backend", s["backend"], BACKENDS)
    _choice("solver.batch", str(s["batch"]), BATCH)
    _finite("solver.dt", s["dt"], 0)
    _finite("solver.max_state", s["max_state"], 0)
    _finite("record.interval", cfg["record"]["interval"], 0)
    _finite("metrics.transient_end", cfg["metrics"]["transient_end"], 0, strict=False)
    _finite("metrics.paper_dt", cfg["metrics"]["paper_dt"], 0)
    dt, horizon = s["dt"], cfg["horizon"]
    if dt > horizon:
        raise UserError(f"must not exceed horizon = {horizon}, got {dt}", "solver.dt")
    # every switching instant on a step boundary
    _steps("horizon", horizon, dt)
    _steps("record.interval", cfg["record"]["interval"], dt)
    if d["period"] is not None:
        _steps("dropout.period", d["period"], dt)
        if d["until"] < horizon:
            _steps("dropout.until", d["until"], dt)
    for v in g["gamma_switch"]:
        if v < horizon:
            _steps("gains.gamma_switch", v, dt)
    # at or beyond the horizon the whole run is transient and the *_steady metrics are NaN, by
    # definition (docs/metrics.md): so they are for every run shorter than the default 2 s
    if 0 < cfg["metrics"]["transient_end"] < horizon:
        _steps("metrics.transient_end", cfg["metrics"]["transient_end"], dt)

    ot = cfg["offtraj"]
    if ot["points"] < 0:
        raise UserError(f"must be >= 0, got {ot['points']}", "offtraj.points")
    _finite("offtraj.radius", ot["radius"], 0, strict=False)

    r = cfg["runner"]
    _choice("runner.executor", r["executor"], EXECUTORS)
    if r["workers"] < 1:
        raise UserError(f"must be >= 1, got {r['workers']}", "runner.workers")
    for key in ("max_jobs", "max_steps", "max_sweep_steps"):
        if r[key] < 1:
            raise UserError(f"must be >= 1, got {r[key]}", f"runner.{key}")
    _finite("runner.max_compile_s", r["max_compile_s"], 0)
    if cfg["plant"]["name"] != "custom" and cfg["plant"]["depends"]:
        raise UserError("only used with plant.name=custom", "plant.depends")
    cost.check_memory(cfg, plant)
    if net["init_file"] is not None:
        sizes = network.layer_sizes(plant.n, plant.m, net["depth"], net["width"], net["bias"])
        load_init_file(net["init_file"], sizes)
    return plant
