"""A config's normal form: keys that change nothing under another key's value, reset to their
defaults before the config is validated and hashed. No numpy or numba: composition imports it."""

from .schema import DisturbanceConfig

# the keys each kind of disturbance reads besides its kind; any other is idle under that kind
USES = {"none": (), "constant": ("amplitude",), "step": ("amplitude", "start"), "sine": ("amplitude", "frequency"),
        "white": ("amplitude",), "band": ("amplitude", "frequency")}
SHAPE_KEYS = ("amplitude", "start", "frequency")


def normal_form(cfg):
    """The config with the disturbance's shape keys reset to their defaults under kind=none, where
    they change nothing: one grid then holds the undisturbed runs beside the disturbed, and they
    are the plain runs (the same run id). Under another kind an idle key is refused (check_disturbance)."""
    d = cfg["disturbance"]
    if d["kind"] == "none":
        cfg = {**cfg, "disturbance": {**d, **{k: getattr(DisturbanceConfig, k) for k in SHAPE_KEYS if k in d}}}
    return cfg
