"""Everything lbexp takes from Hydra and OmegaConf, in one module: the only one that imports them.

Hydra's public API covers composition and the override grammar. The cartesian product of a sweep's
overrides is Hydra's basic sweeper's `split_arguments`, which lives under `hydra._internal`: it is
reached here alone, so a Hydra release that moves it breaks one function (tests/test_grid.py's
grids say when). config/compose.py imports it, so whatever composes loads Hydra; the store, the
reports and the workers never import it (tests/test_core_purity.py).
"""

from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep
from hydra.errors import HydraException, MissingConfigException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

# what a composition or a parse raises on the user's input (compose.py turns them into UserError)
ERRORS = (HydraException, MissingConfigException, OmegaConfBaseException)

__all__ = ["ChoiceSweep", "ConfigStore", "ERRORS", "GlobalHydra", "HydraException", "IntervalSweep", "OmegaConf",
           "OmegaConfBaseException", "RangeSweep", "compose", "group_options", "initialize_config_dir",
           "parse_override", "parser", "split_arguments", "writable"]


def writable(node):
    """The OmegaConf node of a frozen schema dataclass, made writable: OmegaConf marks a frozen
    dataclass's node read-only, and Hydra merges the group files and the overrides into it."""
    def clear(cfg):
        OmegaConf.set_readonly(cfg, None)
        for key in (range(len(cfg)) if OmegaConf.is_list(cfg) else cfg):
            child = cfg._get_node(key)
            if OmegaConf.is_config(child):
                clear(child)
    out = OmegaConf.structured(node)
    clear(out)
    return out


def parser():
    """The override parser of the active Hydra context (it knows the config groups)."""
    return OverridesParser.create(config_loader=GlobalHydra.instance().config_loader())


def parse_override(text):
    """One override parsed outside any context (a search expression of lbexp tune)."""
    return OverridesParser.create().parse_override(text)


def group_options(group):
    """The options Hydra finds for a config group in the active context."""
    return GlobalHydra.instance().config_loader().get_group_options(group)


def split_arguments(parsed):
    """The grid of parsed overrides: one list of override strings per job, in Hydra's order."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    return BasicSweeper.split_arguments(parsed, None)[0]
