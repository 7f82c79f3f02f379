"""A config's normal form: keys that change nothing under another key's value, reset to their
defaults before the config is validated and hashed. No numpy or numba: composition imports it."""

from .schema import DisturbanceConfig, LawConfig

# the keys each kind of disturbance reads besides its kind; any other is idle under that kind
USES = {"none": (), "constant": ("amplitude",), "step": ("amplitude", "start"), "sine": ("amplitude", "frequency"),
        "white": ("amplitude",), "band": ("amplitude", "frequency")}
SHAPE_KEYS = ("amplitude", "start", "frequency")
# the law.* keys each law.kind reads (core/composite.py); the others are idle under it
LAW_USES = {"gradient": (), "traditional": ("k_theta",), "observer": ("alpha2", "kf"),
            "composite": ("beta0", "kappa0", "k_theta", "alpha2", "alpha3", "kf", "gamma_norm")}
LAW_KEYS = ("beta0", "kappa0", "k_theta", "alpha2", "alpha3", "kf", "gamma_norm")


def normal_form(cfg):
    """The config with the disturbance's shape keys reset to their defaults under kind=none, where
    they change nothing: one grid then holds the undisturbed runs beside the disturbed, and they
    are the plain runs (the same run id). Under another kind an idle key is refused (check_disturbance)."""
    d = cfg["disturbance"]
    if d["kind"] == "none":
        cfg = {**cfg, "disturbance": {**d, **{k: getattr(DisturbanceConfig, k) for k in SHAPE_KEYS if k in d}}}
    # so with the law: one experiment's law.* serve every arm, and the traditional arm's run id
    # does not depend on the composite arm's beta0 (an unknown kind is refused by validation)
    law = cfg.get("law")
    if isinstance(law, dict) and law.get("kind") in LAW_USES:
        uses = LAW_USES[law["kind"]]
        cfg = {**cfg, "law": {**law, **{k: getattr(LawConfig, k) for k in LAW_KEYS if k in law and k not in uses}}}
        dev = cfg.get("deviation")
        if isinstance(dev, dict):       # the composite code's two departures, idle under the other laws
            idle = {"gamma_first": law["kind"] != "composite", "fhat_lag": law["kind"] not in ("composite", "observer")}
            cfg = {**cfg, "deviation": {**dev, **{k: False for k, off in idle.items() if off and k in dev}}}
    return cfg
