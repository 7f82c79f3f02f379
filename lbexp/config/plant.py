"""The plant a config names, resolved (built in, deviated, or a user's module), and the checks
that depend on it: gains.alpha for a second-order plant, the disturbance.* keys."""

import math

from ..core import plants
from ..errors import UserError
from .checks import choice, finite
from .normal import SHAPE_KEYS, USES


def plant_of(cfg):
    """The Plant a config names (built-in, or custom via plant.target = 'module:attr')."""
    p = cfg.plant
    if p.name == "custom":
        from .user_plant import load
        return load(p.target)
    choice("plant.name", p.name, plants.BUILTIN + ("custom",))
    if p.target is not None:
        raise UserError("only used with plant.name=custom", "plant.target")
    dev = cfg.deviation
    for key, plant in DEVIATED_PLANT.items():
        if getattr(dev, key) and p.name != plant:
            raise UserError(f"applies to plant {plant} only, not {p.name}", f"deviation.{key}")
    on = [key for key in DEVIATED_PLANT if getattr(dev, key)]
    return plants.get(p.name, on[0] if on else None)


# the deviations that replace a plant function by the authors' (plants.DEVIATED), and the plant each applies to
DEVIATED_PLANT = {"xd5_dot": "five_state", "xd1_dot_sign": "second", "drift_without_minv": "two_link"}


def plant_resolver():
    """plant_of with a memory, for one sweep: each distinct plant (the keys plant_of reads) is
    resolved once however many configs name it, and handed to every step that needs it (the cost
    check, the preflight, a batch's Problems), so a custom plant's file is read and hashed once."""
    seen = {}

    def resolve(cfg):
        dev = cfg.deviation
        key = (cfg.plant.name, cfg.plant.target, tuple(k for k in DEVIATED_PLANT if getattr(dev, k)))
        if key not in seen:
            seen[key] = plant_of(cfg)
        return seen[key]
    return resolve


def check_order(cfg, plant):
    """gains.alpha, the filtered error's gain, belongs to a second-order plant and to it only."""
    alpha = cfg.gains.alpha
    if plant.order == 2:
        if alpha is None:
            raise UserError(f"needs a value for the second-order plant {cfg.plant.name} (r = e_dot + alpha e)",
                            "gains.alpha")
        finite("gains.alpha", alpha, 0)
    elif alpha is not None:
        raise UserError(f"only used with a second-order plant ({', '.join(plants.SECOND_ORDER)}), not "
                        f"{cfg.plant.name}", "gains.alpha")


# the largest |SNR| with a meaning in float64: beyond +313 dB the noise is below the last bit of the
# signal (it changes nothing), beyond -313 dB over 2^52 times the signal (10^(SNR/20) overflows at 6165)
SNR_DB_MAX = 20 * math.log10(2.0 ** 52)


def check_disturbance(cfg, plant):
    """disturbance.*: each key checked against its kind; a value that would change nothing is refused."""
    from .schema import DisturbanceConfig
    d = cfg.disturbance
    kind = d.kind
    choice("disturbance.kind", kind)
    finite("disturbance.amplitude", d.amplitude)
    finite("disturbance.start", d.start, 0, strict=False)
    finite("disturbance.frequency", d.frequency, 0)
    for key in SHAPE_KEYS:
        if key not in USES[kind] and getattr(d, key) != getattr(DisturbanceConfig, key):
            users = [k for k, uses in USES.items() if key in uses]
            raise UserError(f"has no effect with disturbance.kind={kind} (used by kind {' or '.join(users)})",
                            f"disturbance.{key}")
    if kind != "none" and d.amplitude == 0.0:
        raise UserError(f"0 makes disturbance.kind={kind} change nothing (leave out the disturbance, or give an "
                        "amplitude)", "disturbance.amplitude")
    if kind in ("white", "band") and d.amplitude < 0:
        raise UserError(f"must be >= 0 for disturbance.kind={kind} (a standard deviation), got {d.amplitude!r}",
                        "disturbance.amplitude")
    if kind == "step" and d.start >= cfg.horizon:
        raise UserError(f"the step at {d.start:g} s comes after the run ends (horizon = {cfg.horizon:g} s)",
                        "disturbance.start")
    if kind in ("sine", "band") and 2.0 * math.pi * d.frequency * cfg.solver.dt > 1.0:
        what = "the cutoff" if kind == "band" else "the sine at"
        raise UserError(f"{what} {d.frequency:g} Hz is not resolved by solver.dt = {cfg.solver.dt:g} "
                        "(needs 2 pi frequency dt <= 1)", "disturbance.frequency")
    if d.noise_std is not None and d.noise_snr_db is not None:
        raise UserError("give disturbance.noise_std or disturbance.noise_snr_db, not both", "disturbance.noise_snr_db")
    if d.noise_std is not None:
        finite("disturbance.noise_std", d.noise_std, 0, strict=False)
    if d.noise_snr_db is not None:
        finite("disturbance.noise_snr_db", d.noise_snr_db)
        if abs(d.noise_snr_db) > SNR_DB_MAX:
            raise UserError(f"must lie within +-{SNR_DB_MAX:.1f} dB, got {d.noise_snr_db!r} (beyond, the noise is "
                            "below the signal's last bit or over 2^52 times the signal)", "disturbance.noise_snr_db")
    if d.u_max is not None:
        finite("disturbance.u_max", d.u_max, 0)
    finite("disturbance.uncertainty", d.uncertainty, 0, strict=False)
    if d.uncertainty >= 1:
        raise UserError(f"must be below 1 (a share: 0.1 is +-10 %), got {d.uncertainty!r}", "disturbance.uncertainty")
    if d.uncertainty > 0 and not plant.nominal:
        raise UserError(f"plant {cfg.plant.name} has no parameters to perturb (a plant with them: "
                        f"{', '.join(n for n in plants.BUILTIN if plants.get(n).nominal)})", "disturbance.uncertainty")
