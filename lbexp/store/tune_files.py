"""lbexp tune's files under the store: its Optuna studies database and the fair comparisons' plans."""

import dataclasses
import json
from dataclasses import dataclass

from ..errors import UserError
from .files import read_text, write_bytes


@dataclass(frozen=True)
class ControllerPlan:
    """One controller of a fair comparison: its tuning study and the trial it is judged at."""
    study: str                  # the Optuna study it was tuned in
    tuned_variant: str          # the variant tuned (its structure)
    paper_variant: str          # the variant at the paper's gains
    search: dict                # key -> search expression
    paper_on_tuning_seeds: list  # the objectives at the paper's gains on the tuning seeds
    paper: dict                 # gains: ke, ks, gamma, gamma_switch
    trial: int                  # the trial judged at
    params: dict                # its parameters
    values: list                # its objectives on the tuning seeds
    tuned: dict                 # its gains
    at_bounds: list = ()        # [key, 'lower' | 'upper', value] within 1 % of a search bound
    sampler_seed: int = None    # its sampler's seed (studies/fair.controller_seed); None in plans from before


@dataclass(frozen=True)
class FairPlan:
    """What `lbexp tune experiment=fair_table1` did, for `lbexp report fair` to read."""
    study: str
    objectives: list
    statistic: str
    trials: int
    tuning_seeds: list          # [first, last]
    heldout_seeds: list         # [first, last]
    controllers: dict           # controller -> ControllerPlan, the first two the comparison
    budget: dict                # controller, objective, value: the bound of the two-objective choice

    def to_json(self):
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data):
        return cls(**{**data, "controllers": {k: ControllerPlan(**v) for k, v in data["controllers"].items()}})


class TuneFiles:
    """STORE/tune: studies.db (SQLite), fair-<study>.json; tune/.lock while a study is created."""
    DIR = "tune"
    STUDIES_DB = "studies.db"

    def __init__(self, root):
        self.root = root

    def tune_dir(self, create=False):
        """STORE/tune, where lbexp tune keeps its studies and plans (created when asked)."""
        d = self.root / self.DIR
        if d.exists() and not d.is_dir():
            raise UserError(f"{d} is a file, where lbexp keeps its studies; move it away", "--store")
        if create:
            try:
                d.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UserError(f"cannot create {d}: {exc.strerror}", "--store") from None
        return d

    def studies_db(self, create=False):
        """The SQLite file of lbexp tune's Optuna studies."""
        db = self.tune_dir(create) / self.STUDIES_DB
        if db.exists() and not db.is_file():
            raise UserError(f"{db} is not a file; move it away (lbexp keeps its studies there)", "--store")
        return db

    def plan_path(self, study):
        """The fair comparison plan of `study` (a label checked to be a safe file name)."""
        return self.tune_dir() / f"fair-{study}.json"

    def write_plan(self, study, plan):
        self.tune_dir(create=True)
        write_bytes(self.plan_path(study), (json.dumps(plan.to_json(), indent=1, default=float) + "\n").encode())

    def read_plan(self, study):
        """The plan `lbexp tune experiment=fair_table1` wrote for `study`; None if there is none."""
        path = self.plan_path(study)
        if not path.exists():
            return None
        try:
            return FairPlan.from_json(json.loads(read_text(path)))
        except (OSError, ValueError, TypeError, KeyError, AttributeError) as exc:
            raise UserError(f"{path} is not a readable plan ({exc}); run lbexp tune experiment=fair_table1 again",
                            "--study") from None

