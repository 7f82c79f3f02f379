"""Structured-config schemas: a typo, a wrong type or a missing value fails at composition.

The dataclasses are frozen: an instance is the resolved config (config/resolved.py), which nothing
after composition can change. Hydra composes on writable copies of them (register()).

Every default is written here and only here (tests/test_defaults.py holds the YAML group files,
core and the run id to that). A field's metadata says what else a layer needs to know of it:
- neutral: the key was added after the store's first runs at NUMERICS_VERSION 3, and at its default
  it leaves the numbers as they were, so the run id leaves it out there (record/identity.py);
- hashed=False: it says how a run is executed, not what is computed (kept out of the run id);
- label: a membership the store records beside the run (study, variant), never hashed;
- unit: of a physical quantity (docs/configuration.md).
"""

from dataclasses import MISSING, dataclass, fields, is_dataclass
from dataclasses import field as _field
from functools import lru_cache
from typing import Dict, List, Optional


def field(default=MISSING, *, default_factory=MISSING, neutral=False, hashed=True, label=False, unit=None,
          allowed=None):
    """dataclasses.field with lbexp's metadata (the module's docstring); `allowed`: the values a
    key may take, which validation checks (checks.choice) and docs/configuration.md lists."""
    meta = {"neutral": neutral, "hashed": hashed and not label, "label": label, "unit": unit, "allowed": allowed}
    return _field(default=default, default_factory=default_factory, metadata=meta)


def neutral(default, allowed=None):
    return field(default, neutral=True, allowed=allowed)


@dataclass(frozen=True)
class PlantConfig:
    name: str = "paper"                 # a built-in plant (lbexp/core/plants) or "custom"
    x0: Optional[List[float]] = None    # None: the plant's own x(0)
    target: Optional[str] = None        # "pkg.module:prefix" of a user plant (with plant.name=custom)
    depends: List[str] = field(default_factory=list)   # the user plant's other source files (paths, globs)


@dataclass(frozen=True)
class NetworkConfig:
    depth: int = 7
    width: int = 10
    activation: str = field("tanh", allowed=("tanh", "sigmoid", "softplus", "swish"))   # core/activations.NAMES
    bias: bool = True
    init: str = field("normal", allowed=("normal", "uniform", "authors"))   # authors: the authors' MATLAB stream
    init_std: float = 3.1622776601683795   # sqrt(10): the paper's N(0, 10) read as variance 10
    init_low: Optional[float] = neutral(None)    # uniform / authors: U[init_low, init_high); None: uniform on +-sqrt(3) init_std,
    init_high: Optional[float] = neutral(None)   # authors [0, 10)
    init_file: Optional[str] = None
    enabled: bool = neutral(True)                # false: no network (Phi_hat = 0, no update law): the feedback baseline
    arch: str = neutral("dense", ("dense", "resnet", "mono", "chain"))   # blocks of depth x width composed (core/resnet.py)
    blocks: int = neutral(1)                     # m, the blocks of a composed network (each n -> n); 1 with dense
    bias_every: bool = neutral(False)            # a bias on every layer, not the input's alone (law.kind other than gradient)


@dataclass(frozen=True)
class DropoutConfig:
    period: Optional[float] = field(0.1, unit="s")
    keep: Optional[int] = 5
    until: Optional[float] = field(2.0, unit="s")
    policy: str = neutral("random", ("random", "authors", "keep_last", "file"))   # lbexp/core/dropout.py
    masks_file: Optional[str] = neutral(None)    # policy=file: an .npz with `masks` (P, depth, width) of 0/1


@dataclass(frozen=True)
class DeviationConfig:
    """The authors' code's departures from the mathematics, each reproducible on request and off
    in every experiment of lbexp's own (docs/authors-code.md names the file and line of each)."""
    xd5_dot: bool = neutral(False)               # five_state: d/dt x_d5 without its chain-rule factor cos t
    dphi_point: bool = neutral(False)            # phi' of hidden layers 2..k taken after phi is overwritten
    xd1_dot_sign: bool = neutral(False)          # second: the sign of d/dt x_d1 flipped
    offtraj_at_state: bool = neutral(False)      # off-trajectory error with Phi_hat at the state, not at the test point
    drift_without_minv: bool = neutral(False)    # two_link: q_ddot = -(V_m + F_d) q_dot + M^-1 tau, as the composite code
    grad_transposed: bool = neutral(False)       # each weight moved by its transpose's gradient (the ResNet code's blockgrads.m)
    gamma_first: bool = neutral(False)           # law.kind=composite: theta_dot uses Gamma after this step's update (DNNSim.m)
    fhat_lag: bool = neutral(False)              # law observer: f_hat from r_n and r_hat_{n+1}, one step behind (DNNSim.m)


@dataclass(frozen=True)
class DisturbanceConfig:
    """What the plant meets besides the controller, the same for every arm of a comparison (hashed);
    every random draw from the run's seed (core/disturbance.py, docs/configuration.md)."""
    kind: str = neutral("none", ("none", "constant", "step", "sine", "white", "band"))   # on the dynamics, where u enters
    amplitude: float = neutral(0.0)              # constant, step, sine: the value; white: the intensity; band: the std
    start: float = field(0.0, neutral=True, unit="s")   # step: the time it starts
    frequency: float = field(1.0, neutral=True, unit="Hz")   # sine: its frequency; band: the low-pass cutoff
    noise_std: Optional[float] = neutral(None)   # measurement noise on the state the controller sees, std ...
    noise_snr_db: Optional[float] = neutral(None)    # ... or by SNR in dB against the RMS of each x_d component
    u_max: Optional[float] = neutral(None)       # actuator saturation |u_i| <= u_max
    uncertainty: float = neutral(0.0)            # second-order plants: each parameter scaled by U[1 - p, 1 + p] per seed


@dataclass(frozen=True)
class GainsConfig:
    ke: float = 10.5                    # on the tracked error: e, or r for a second-order plant (k_r)
    ks: float = 1.5                     # on its sign
    alpha: Optional[float] = neutral(None)       # second-order plants only: r = e_dot + alpha e
    gamma: List[float] = field(default_factory=lambda: [100.0, 40.0])
    gamma_switch: List[float] = field(default_factory=lambda: [2.0], unit="s")


@dataclass(frozen=True)
class LawConfig:
    """The update law (core/composite.py, docs/composite.md): lbexp's gradient law of the Lb-DDNN
    paper, or the composite Lb-DNN's family on a second-order plant, Gamma(0) = gains.gamma[0] I,
    k_r = gains.ke, alpha_1 = gains.alpha."""
    kind: str = neutral("gradient", ("gradient", "traditional", "composite", "observer"))
    beta0: float = neutral(10.0)                 # composite: the largest forgetting rate
    kappa0: Optional[float] = neutral(None)      # composite: the bound on ||Gamma||; None: 2 ||Gamma(0)||
    k_theta: float = neutral(1e-4)               # traditional, composite: the leakage -k_theta Gamma theta_hat
    alpha2: float = neutral(10.0)                # the observer's gain on r - r_hat
    alpha3: float = neutral(20.0)                # composite: the prediction error's weight
    kf: float = neutral(10.0)                    # the observer's k_f (the paper's 10; the code's 20)
    gamma_norm: str = neutral("bound", ("bound", "power"))   # composite: ||Gamma|| as bound (c_n, exact while a direction is unexcited) or power


@dataclass(frozen=True)
class TestsetConfig:
    """The composite paper's test set: points uniform in the box [-half_width, half_width)^n, drawn
    once per run from its seed; testset_ferr is the mean of norm(f - Phi_hat(theta_hat(T))) over them."""
    points: int = neutral(0)
    half_width: float = neutral(0.25)


@dataclass(frozen=True)
class ProjectionConfig:
    kind: str = field("ball", allowed=("ball", "none", "sigma"))
    theta_bar: Optional[float] = None   # None: margin * ||theta_hat(0)||
    margin: Optional[float] = 2.0
    sigma: Optional[float] = neutral(None)       # kind=sigma: theta_dot = Gamma (Phi'^T e - sigma theta_hat) (sigma-modification)


@dataclass(frozen=True)
class SolverConfig:
    method: str = field("rk4", allowed=("euler", "rk4"))   # core/integrate.METHODS
    dt: float = field(1e-4, unit="s")
    max_state: float = 1e6              # |x_i| beyond this ends the run as diverged
    backend: str = field("kernel", allowed=("kernel", "reference"))   # compiled, or numpy (slow)
    batch: str = field("auto", hashed=False, allowed=("auto", "1", "2", "4", "8"))   # seeds a vector lane group: auto, the host's width


@dataclass(frozen=True)
class RecordConfig:
    # the paper's 0.01 s grid (docs/store.md, "What a run stores"): no metric reads the trajectory, and
    # 1 ms samples made the store ten times larger for figures that look the same; record.interval=1e-3 on request
    interval: float = field(1e-2, unit="s")


@dataclass(frozen=True)
class MetricsConfig:
    transient_end: float = field(2.0, unit="s")
    paper_dt: float = field(0.01, unit="s")


@dataclass(frozen=True)
class OfftrajConfig:
    points: int = 1000
    radius: float = 1.0


@dataclass(frozen=True)
class RunnerConfig:
    workers: int = 2
    executor: str = field("process", allowed=("process", "dask", "serial"))
    address: Optional[str] = None       # dask scheduler, e.g. tcp://host:8786
    max_jobs: int = 5000
    max_steps: int = 100_000_000        # a run of more steps asks for --yes (lbexp/config/cost.py)
    max_sweep_steps: int = 10_000_000_000
    max_compile_s: float = field(600.0, unit="s")   # a network pass whose compilation would take longer asks for --yes
    max_input_mb: float = field(64.0, unit="MiB")   # the largest input file (init, masks, plant sources) read, on disk and unpacked
    max_gamma_mb: float = field(2048.0, unit="MiB")   # the composite law's Gamma and its Cholesky factor, 16 P^2 bytes


@dataclass(frozen=True)
class TuneConfig:
    """`lbexp tune` (lbexp/studies/tune.py); not hashed: a trial's runs are ordinary runs."""
    trials: int = 20                    # completed trials to reach (a resumed study counts those it has)
    timeout: Optional[float] = field(None, unit="s")    # after which no new trial starts
    seeds: int = 8                      # tuning seeds: seed_base .. seed_base + seeds - 1
    seed_base: int = 1000               # away from the held-out seeds 0 .. heldout - 1
    objectives: List[str] = field(default_factory=lambda: ["e_rms"])   # one: TPE; several: NSGA-II (Pareto)
    statistic: str = field("median", allowed=("median", "mean", "max"))   # over the tuning seeds
    sampler_seed: int = 0
    name: Optional[str] = None          # the Optuna study; default: a digest of what defines it
    search: Dict[str, str] = field(default_factory=dict)    # key -> distribution, as on the command line
    # the fair comparison (experiment=fair_table1): controller (its paper-gain variant) -> the
    # variant tuned for it; each is tuned alone, then all are judged on the held-out seeds
    controllers: Dict[str, str] = field(default_factory=dict)
    # controller -> search keys it does not have (a null baseline has no Gamma to tune): left out of its search
    fixed: Dict[str, List[str]] = field(default_factory=dict)
    heldout: int = 30                   # held-out seeds of the comparison: 0 .. heldout - 1
    heartbeat: int = field(10, unit="s")    # between a running trial's heartbeats (a dead tuner's trial fails after 2)


@dataclass(frozen=True)
class Config:
    seed: int = 0
    horizon: float = field(10.0, unit="s")
    study: str = field("default", label=True)
    variant: str = field("default", label=True)    # the Table I row, or default
    plant: PlantConfig = field(default_factory=PlantConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    dropout: DropoutConfig = field(default_factory=DropoutConfig)
    deviation: DeviationConfig = field(default_factory=DeviationConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    gains: GainsConfig = field(default_factory=GainsConfig)
    law: LawConfig = field(default_factory=LawConfig)
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    offtraj: OfftrajConfig = field(default_factory=OfftrajConfig)
    testset: TestsetConfig = field(default_factory=TestsetConfig)
    runner: RunnerConfig = field(default_factory=RunnerConfig, hashed=False)
    tune: TuneConfig = field(default_factory=TuneConfig, hashed=False)


def group_of(f):
    """The schema node of a field that is a group (NetworkConfig for Config.network), else None."""
    return f.type if isinstance(f.type, type) and is_dataclass(f.type) else None


def leaves(node, prefix=()):
    """(path, dataclasses.Field) of every leaf of a schema node, in declaration order."""
    for f in fields(node):
        if group_of(f) is not None:
            yield from leaves(f.type, prefix + (f.name,))
        else:
            yield prefix + (f.name,), f


def default_of(f):
    return f.default_factory() if f.default_factory is not MISSING else f.default


def neutral_values():
    """{(group, key): its default} of the neutral fields: left out of the run id at that value."""
    return {path: default_of(f) for path, f in leaves(Config) if f.metadata.get("neutral")}


def unhashed():
    """The groups (runner, tune) and the (group, key) leaves that say how a run is executed."""
    groups = tuple(f.name for f in fields(Config) if group_of(f) is not None and not f.metadata.get("hashed", True))
    keys = tuple(path for path, f in leaves(Config) if len(path) == 2 and path[0] not in groups
                 and not f.metadata.get("hashed", True))
    return groups, keys


def allowed():
    """{dotted key: the values it may take} of every field that names them (checks.choice reads them)."""
    return dict(_allowed())


@lru_cache(maxsize=None)
def _allowed():
    # the schema is fixed once imported, and walking it costs 0.1 ms: validation asks a dozen times a config
    return tuple((".".join(path), f.metadata["allowed"]) for path, f in leaves(Config) if f.metadata.get("allowed"))


def allowed_of(key):
    return dict(_allowed())[key]


def units():
    """{dotted key: unit} of every field that has one (docs/configuration.md lists them)."""
    return {".".join(path): f.metadata["unit"] for path, f in leaves(Config) if f.metadata.get("unit")}


def labels():
    """The top-level keys that are memberships (study, variant)."""
    return tuple(f.name for f in fields(Config) if f.metadata.get("label"))


def fill(cfg, node=None):
    """`cfg` (a dict) with every key of the schema it lacks set to the field's default, recursively;
    keys the schema does not know are kept. The one migration of configs stored before a key
    existed: it reads the schema, so no layer keeps a copy of a default."""
    node = Config if node is None else node
    out = dict(cfg)
    for f in fields(node):
        sub = group_of(f)
        if sub is not None:
            if f.name not in out:
                out[f.name] = fill({}, sub)
            elif isinstance(out[f.name], dict):
                out[f.name] = fill(out[f.name], sub)
            # a group that is not a mapping is left as it is: whoever reads it says it is corrupt
        elif f.name not in out:
            out[f.name] = default_of(f)
    return out


SCHEMA_SUFFIX = "_schema"


def is_schema(name):
    """Whether a group option's name is one of the schema nodes register() adds (not an option)."""
    return name.endswith(SCHEMA_SUFFIX)


def register():
    # imported here, not at module level: the store, the reports and the workers read these
    # dataclasses for the column schema and must not load Hydra for it
    from . import conf_dir
    from .hydra_adapter import ConfigStore, writable
    cs = ConfigStore.instance()
    cs.store(name="lbexp_schema", node=writable(Config))
    # every group of Config with options in conf/ (each option's defaults name its group's schema)
    for group, node in option_groups(conf_dir()):
        cs.store(group=group, name=group + SCHEMA_SUFFIX, node=writable(node))


def option_groups(conf):
    """(name, dataclass) of each group of Config that has a directory of options in `conf`."""
    import os
    return [(f.name, group_of(f)) for f in fields(Config)
            if group_of(f) is not None and os.path.isdir(os.path.join(conf, f.name))]
