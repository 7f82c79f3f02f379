"""Configuration: structured-config schemas, composition, validation, sweep expansion.

Hydra and OmegaConf are imported by lbexp/config/hydra_adapter.py alone, which compose.py,
sweep.py and schema.register load when they compose; never at the import of this package or of
the schema: the store, the reports and the workers read the schema's dataclasses without them.
"""

from importlib import resources
from pathlib import Path


def conf_dir():
    """The packaged config directory (the repo's conf/, installed as lbexp.conf).

    Imported from a source checkout (tests run from the repo root), lbexp.conf does not exist
    as a package and the repo's conf/ is used directly.
    """
    try:
        return str(resources.files("lbexp.conf"))
    except ModuleNotFoundError:
        return str(Path(__file__).resolve().parents[2] / "conf")
