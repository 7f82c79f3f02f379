"""law.*, network.bias_every, testset.* and the composite family's deviations: what each law
needs and refuses (core/composite.py). Each check names its key."""

import math

from ..errors import UserError
from .checks import choice, finite

# 8 bytes for Gamma and 8 for the Cholesky factor lambda_min needs, per entry
GAMMA_BYTES_PER_ENTRY = 16


def composite_weights(cfg, plant):
    """P of the composite family's network (a bias on every layer), in Python integers."""
    d, w, n, m = int(cfg.network.depth), int(cfg.network.width), plant.n, plant.m
    return (n + 1) * w + (d - 1) * (w + 1) * w + (w + 1) * m


def gamma_bytes(cfg, plant):
    P = composite_weights(cfg, plant)
    b = GAMMA_BYTES_PER_ENTRY * P * P
    return float(b) if b < 1e308 else math.inf


def check_law(cfg, plant):
    lw, net, dev = cfg.law, cfg.network, cfg.deviation
    choice("law.kind", lw.kind)
    if cfg.testset.points < 0:
        raise UserError(f"must be >= 0, got {cfg.testset.points}", "testset.points")
    finite("testset.half_width", cfg.testset.half_width, 0)
    if lw.kind == "gradient":
        for key in ("bias_every",):
            if getattr(net, key):
                raise UserError("is the composite family's network (law.kind traditional, composite or observer); "
                                "the gradient law's has the input's bias only", f"network.{key}")
        return
    if plant.order != 2 or plant.name not in ("two_link", "two_link+drift_without_minv"):
        raise UserError(f"{lw.kind} runs on the built-in second-order plant two_link, not {cfg.plant.name}", "law.kind")
    if not net.bias_every:
        raise UserError(f"law.kind={lw.kind} uses the composite code's network, a bias on every layer: "
                        "set network.bias_every=true", "network.bias_every")
    if net.arch != "dense":
        raise UserError(f"law.kind={lw.kind} needs a dense network, not {net.arch}", "network.arch")
    if cfg.dropout.period is not None:
        raise UserError(f"law.kind={lw.kind} has no dropout: set dropout=none", "dropout.period")
    if cfg.solver.method != "euler":
        raise UserError(f"law.kind={lw.kind} is stepped by explicit Euler, as its paper and code are: set "
                        f"solver=euler, not {cfg.solver.method}", "solver.method")
    if cfg.projection.kind == "sigma":
        raise UserError(f"law.kind={lw.kind} has its own leakage (law.k_theta): use projection=ball or none",
                        "projection.kind")
    if net.init_file is not None:
        raise UserError("holds the gradient law's layout (the input's bias only); the composite family "
                        "draws theta_hat(0) (network.init)", "network.init_file")
    for key in ("dphi_point", "grad_transposed", "offtraj_at_state"):
        if getattr(dev, key):
            raise UserError(f"is a deviation of another code, not used with law.kind={lw.kind}", f"deviation.{key}")
    g = cfg.gains
    if len(g.gamma) != 1:
        raise UserError(f"law.kind={lw.kind} takes one value, Gamma(0) = gamma I (the composite law moves Gamma "
                        f"itself), got {len(g.gamma)}", "gains.gamma")
    choice("law.gamma_norm", lw.gamma_norm)
    finite("law.beta0", lw.beta0, 0, strict=False)
    finite("law.k_theta", lw.k_theta, 0, strict=False)
    finite("law.alpha2", lw.alpha2, 0)
    finite("law.alpha3", lw.alpha3, 0, strict=False)
    finite("law.kf", lw.kf, 0)
    if lw.kind == "composite":
        if not g.gamma[0] > 0:
            raise UserError(f"law.kind=composite needs Gamma(0) = gamma I positive definite: gamma > 0, got "
                            f"{g.gamma[0]!r}", "gains.gamma")
        if lw.kappa0 is not None:
            finite("law.kappa0", lw.kappa0, 0)
            if not lw.kappa0 > g.gamma[0]:
                raise UserError(f"must exceed ||Gamma(0)|| = gains.gamma[0] = {g.gamma[0]!r} (the paper's "
                                f"||Gamma(t0)|| < kappa0), got {lw.kappa0!r}", "law.kappa0")
        if lw.beta0 * cfg.solver.dt >= 1.0:
            raise UserError(f"law.beta0 * solver.dt = {lw.beta0 * cfg.solver.dt:g} must be below 1, or Euler's "
                            "forgetting step overshoots kappa0", "law.beta0")
        need, cap = gamma_bytes(cfg, plant), float(cfg.runner.max_gamma_mb) * 2 ** 20
        if need > cap:
            from .cost import human_bytes
            raise UserError(f"Gamma is P x P with P = {composite_weights(cfg, plant)} weights: "
                            f"{human_bytes(need)} with its Cholesky factor, more than runner.max_gamma_mb = "
                            f"{cfg.runner.max_gamma_mb:g} MiB", "network.width")
