"""One run: resolved config (schema.Config) -> Problem -> core simulation -> metrics and trajectories.

No I/O beyond reading the input files a config names (network.init_file, dropout.masks_file);
usable from a notebook:

    from lbexp import api
    cfg = api.compose(["dropout=none", "horizon=2"])
    res = api.simulate(cfg)        # res.metrics (dict), res.trajectories (pandas DataFrame)
"""

import math
from dataclasses import dataclass

import numpy as np

from ..config.inputs import init_blocks, load_init_file, load_masks_file
from ..config.limits import cap_bytes
from ..config.plant import plant_of
from ..core import closed_loop, composite, learning, metrics, network, plants, problem, sums
from ..core.compiled import host, target
from ..core.offtraj import offtraj, rms_max
from ..errors import UserError


@dataclass(frozen=True)
class Result:
    metrics: dict
    traj: np.ndarray
    columns: list
    layers: np.ndarray = None          # the learning diagnostics' per-layer table (core/learning.py)
    layer_columns: list = None

    @property
    def trajectories(self):
        import pandas as pd
        return pd.DataFrame(self.traj, columns=self.columns)


def prepare(cfg, file_digests=None, plant=None):
    """The Problem for a validated config; checks theta_hat(0) against the projection ball.

    With `file_digests` (identity.digests when the run_id was computed), network.init_file must
    still hold the bytes its digest names. `plant`: the config's Plant if the caller has it
    (config.plant.plant_resolver), else resolved here."""
    plant = plant or plant_of(cfg)
    net = cfg.network
    init = None
    if net.init_file is not None:
        sizes = network.layer_sizes(plant.n, plant.m, net.depth, net.width, net.bias)
        init = load_init_file(net.init_file, sizes, (file_digests or {}).get("init_file"), cap_bytes(cfg),
                              init_blocks(net))
    masks = None
    drop = cfg.dropout
    if drop.policy == "file":
        masks = load_masks_file(drop.masks_file, int(net.depth) * int(net.blocks), int(net.width),
                                (file_digests or {}).get("masks_file"), cap_bytes(cfg))
    p = problem.build(cfg, plant, init, masks)
    if p.theta0_norm > p.theta_bar:
        raise UserError(f"{p.theta_bar:g} is smaller than ||theta_hat(0)|| = {p.theta0_norm:g} for seed {cfg.seed}",
                        "projection.theta_bar")
    return p


def simulate(cfg, p=None, file_digests=None):
    """Run one resolved, validated config; never raises on divergence (status 'diverged')."""
    p = p or prepare(cfg, file_digests)
    if p.law is not None:
        sim = host.simulate_composite if cfg.solver.backend == "kernel" else composite.simulate
        return _composite_result(cfg, p, sim(p))
    sim = host.simulate if cfg.solver.backend == "kernel" else closed_loop.simulate
    return _result(cfg, p, sim(p), 1)


def lanes(cfg):
    """Seeds one batch of this config carries: solver.batch, `auto` being the host's vector width
    (1 for the reference backend, which has no batched path).

    Asked twice on purpose: the sweep's parent groups seeds into batches by its own answer, and the
    worker that runs a batch asks again for the vector width of its own CPU (a Dask worker's may
    differ). A batch larger than a worker's lanes fails there as a whole and job.execute_batch runs
    its seeds one by one: slower, never a different result (a batched run has the single-seed bits)."""
    b = str(cfg.solver.batch)
    if cfg.solver.backend != "kernel" or cfg.deviation.dphi_point:
        return 1    # the authors' slope point has a single-seed pass only (codegen.source's slope_lag)
    if cfg.network.arch != "dense" or cfg.deviation.grad_transposed:
        return 1    # a composed network's pass (compiled/composed.py) is single-seed only
    if cfg.law.kind != "gradient":
        return 1    # the composite family's loop is single-seed: its cost is Gamma's P^2, not the network
    if cfg.projection.kind == "sigma":
        return 1    # so is sigma-modification: the batched loop fuses the projection's update law
    if cfg.plant.name in plants.SECOND_ORDER:
        return 1    # the batched loop is first-order only: a second-order plant runs seed by seed
    return target.host_lanes() if b == "auto" else int(b)


def simulate_batch(cfgs, file_digests=None):
    """Run configs that differ only in their seed (and labels) as one batch of lanes(cfgs[0])
    lanes: [Result], each with the bits simulate(cfg) gives it (batched.py)."""
    B = lanes(cfgs[0])
    if B == 1:
        return [simulate(cfg, file_digests=file_digests) for cfg in cfgs]
    plant = plant_of(cfgs[0])       # one plant for the batch: its configs differ in their seed alone
    ps = [prepare(cfg, file_digests, plant) for cfg in cfgs]
    raws = host.simulate_batch(ps, B)
    return [_result(cfg, p, raw, len(cfgs)) for cfg, p, raw in zip(cfgs, ps, raws)]


def _result(cfg, p, raw, batch):
    m = metrics.summarize(raw, p.plant.m, p.dt, float(cfg.metrics.paper_dt))
    m.update(learning.summary(p, raw))
    m["batch"] = batch
    m["theta_bar"] = p.theta_bar
    m["theta0_norm"] = p.theta0_norm
    ot = cfg.offtraj
    if raw.status == closed_loop.OK and ot.points > 0:
        X = problem.offtraj_points(cfg, p.plant, int(ot.points), float(ot.radius))
        with np.errstate(all="ignore"):
            at = raw.x_final if cfg.deviation.offtraj_at_state else None
            m["offtraj_rms"], m["offtraj_max"] = offtraj(p.plant, raw.theta_final, tuple(int(s) for s in p.sizes),
                                                         p.act_code, p.bias, X, at, p.net_on, p.blocks, p.arch)
    else:
        m["offtraj_rms"] = m["offtraj_max"] = math.nan
    layers, layer_columns = learning.layer_table(p, raw, closed_loop.snap_every(p))
    return Result(m, raw.traj, closed_loop.traj_columns(p.plant.n, p.plant.m), layers, layer_columns)


def _composite_result(cfg, p, raw):
    """A composite-family run's Result: the metrics of _result's registry, Gamma's, the test set's;
    no layer table (it reads the gradient law's layout)."""
    m = metrics.summarize(raw, p.plant.m, p.dt, float(cfg.metrics.paper_dt))
    m["theta_moved"] = sums.norm(raw.theta_final - p.theta0) / p.theta0_norm if p.theta0_norm > 0 else math.nan
    off = composite.offsets(tuple(int(s) for s in p.sizes))
    m["learn_layers"] = int(sum(sums.norm(raw.theta_final[a:b] - p.theta0[a:b]) >
                                learning.LEARN_THRESHOLD * sums.norm(p.theta0[a:b]) for a, b in zip(off[:-1], off[1:])))
    m["sat_share"] = math.nan
    m["batch"] = 1
    m["theta_bar"] = p.theta_bar
    m["theta0_norm"] = p.theta0_norm
    m.update(raw.extra)
    usable = raw.status == closed_loop.OK and p.law.kind != composite.OBSERVER       # the observer arm has no model to evaluate
    m["offtraj_rms"] = m["offtraj_max"] = m["testset_ferr"] = math.nan
    with np.errstate(all="ignore"):
        if usable and cfg.offtraj.points > 0:
            X = problem.offtraj_points(cfg, p.plant, int(cfg.offtraj.points), float(cfg.offtraj.radius))
            err = composite.model_error(p, raw.theta_final, X)
            m["offtraj_rms"], m["offtraj_max"] = rms_max(err)
        if usable and cfg.testset.points > 0:
            m["testset_ferr"] = sums.mean_fsum(composite.model_error(p, raw.theta_final,
                                                                     problem.testset_points(cfg, p.plant.n)))
    return Result(m, raw.traj, composite.columns(p.plant.n, p.plant.m))
