"""The resolved config: composition makes the schema's frozen dataclasses once, nothing below can
change them, the layers that take a config take only that type, and `plain` gives back the dict
that is hashed and stored."""

import dataclasses
import pickle

import pytest

from lbexp.config import schema
from lbexp.config.compose import compose
from lbexp.config.plant import plant_of
from lbexp.config.resolved import FrozenDict, edit, plain, resolve
from lbexp.core import problem
from lbexp.errors import UserError
from lbexp.execution.job import Job
from lbexp.record.columns import flatten, flatten_stored
from lbexp.record.identity import digests, run_id
from lbexp.record.run_record import Record

SHORT = ["horizon=0.05", "solver.dt=1e-3", "offtraj.points=10"]
# configs of every shape: lists of floats, nulls, a tune search (a mapping leaf), another plant
SHAPES = [[], ["variant=dnn"], ["plant=two_link", "gains.alpha=5", "gains.ke=5"], ["experiment=fair_table1"],
          ["disturbance.kind=band", "disturbance.amplitude=0.5"], ["variant=ladder_r5_dropout"]]


def _groups(cfg):
    return [getattr(cfg, f.name) for f in dataclasses.fields(cfg) if dataclasses.is_dataclass(getattr(cfg, f.name))]


@pytest.mark.parametrize("over", SHAPES, ids=lambda o: o[0] if o else "default")
def test_composition_gives_the_frozen_schema_and_plain_gives_its_dict_back(over):
    cfg = compose(over)
    assert type(cfg) is schema.Config
    assert [type(g) for g in _groups(cfg)] == [schema.group_of(f) for f in dataclasses.fields(cfg)
                                               if schema.group_of(f) is not None]
    d = plain(cfg)
    assert resolve(d) == cfg and plain(resolve(d)) == d
    leaves = [v for g in _groups(cfg) for v in vars(g).values()]
    assert not any(isinstance(v, (list, dict)) and not isinstance(v, FrozenDict) for v in leaves)
    assert any(isinstance(v, tuple) for v in leaves)                   # gains.gamma at least
    assert all(type(v) is list for v in plain(cfg)["gains"].values() if isinstance(v, (list, tuple)))
    back = pickle.loads(pickle.dumps(cfg))
    assert back == cfg and run_id(back) == run_id(cfg) and hash(back) == hash(cfg)
    assert len({cfg, back, edit(cfg, {"seed": 1})}) == 2
    assert type(back.tune.search) is FrozenDict


def test_nothing_below_composition_can_change_it():
    cfg = compose(["experiment=fair_table1"])
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.seed = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gains.ke = 1.0
    with pytest.raises(AttributeError):
        cfg.gains.gamma.append(1.0)                  # a tuple
    search = cfg.tune.search
    assert search                                    # the experiment's search space
    for change in (lambda: search.__setitem__("gains.ke", "1"), lambda: search.update(a=1),
                   lambda: search.pop(next(iter(search))), search.clear, lambda: search.setdefault("x", 1)):
        with pytest.raises(TypeError, match="frozen"):
            change()
    assert cfg == compose(["experiment=fair_table1"])


def test_edit_makes_another_validated_and_leaves_the_first():
    cfg = compose(SHORT)
    other = edit(cfg, {"seed": 4, "study": "s", "gains.gamma": [1.0, 2.0], "gains.gamma.0": 3.0, "tune.sampler_seed": 9})
    assert (other.seed, other.study, other.gains.gamma, other.tune.sampler_seed) == (4, "s", (3.0, 2.0), 9)
    assert other.gains.ke == cfg.gains.ke and other.network == cfg.network
    assert (cfg.seed, cfg.study, cfg.gains.gamma, cfg.tune.sampler_seed) == (0, "default", (100.0, 40.0), 0)
    from lbexp import api
    assert api.edit(cfg, {"gains.ke": 5.0}) == edit(cfg, {"gains.ke": 5.0}) != cfg
    assert run_id(edit(cfg, {"seed": 7})) == run_id(compose(SHORT + ["seed=7"]))
    # as composition would: validated (a seed or a label alone by its own checks), in normal form
    for change, key in (({"seed": -1}, "seed"), ({"study": "a/b"}, "study"), ({"gains.ke": -1.0}, "gains.ke"),
                        ({"network.width": 0}, "network.width"), ({"tune.trials": 0}, "tune.trials"),
                        ({"gains.gamma.5": 1.0}, "gains.gamma.5"), ({"gains.kx": 1.0}, "gains.kx"),
                        ({"gains": 1.0}, "gains")):
        with pytest.raises(UserError) as info:
            edit(cfg, change)
        assert info.value.key == key, (change, str(info.value))
    assert edit(cfg, {"gains.ke": -1.0}, check=False).gains.ke == -1.0
    plainer = edit(cfg, {"disturbance.amplitude": 3.0})         # idle under kind none: normal form resets it
    assert plainer == cfg and run_id(plainer) == run_id(cfg)


def test_resolve_refuses_what_is_not_the_schema_in_one_line():
    d = plain(compose([]))
    for bad, key in (({**d, "extra": 1}, "extra"), ({**d, "gains": {**d["gains"], "kx": 1}}, "gains.kx"),
                     ({k: v for k, v in d.items() if k != "solver"}, "solver"), ({**d, "plant": 3}, "plant")):
        with pytest.raises(UserError) as exc:
            resolve(bad)
        assert exc.value.key == key and "\n" not in str(exc.value)


def test_every_layer_that_takes_a_config_refuses_a_dict():
    cfg = compose(SHORT)
    d = plain(cfg)
    for call, who in ((lambda c: Job("x", c, {}), "Job"), (lambda c: Record("x", c, {}, {}), "Record"),
                      (lambda c: run_id(c, {}), "run_id"), (flatten, "flatten"),
                      (lambda c: problem.build(c, plant_of(cfg)), "problem.build")):
        call(cfg)                                   # the resolved config passes
        with pytest.raises(TypeError, match=f"{who} takes a resolved config"):
            call(d)
    job = Job("x", cfg, {"init_file": "abc"})
    with pytest.raises(TypeError, match="frozen"):
        job.digests["init_file"] = "def"
    with pytest.raises(dataclasses.FrozenInstanceError):
        job.cfg = cfg
    assert pickle.loads(pickle.dumps(job)) == job
    assert flatten(cfg) == flatten_stored(d)
    assert run_id(cfg) == run_id(cfg, digests(cfg))


def _calls(fn):
    import ast
    return {n.func.id if isinstance(n.func, ast.Name) else n.func.attr for n in ast.walk(fn)
            if isinstance(n, ast.Call) and isinstance(n.func, (ast.Name, ast.Attribute))}


def test_a_config_is_made_by_compose_and_changed_by_edit_alone():
    """normal_form -> resolve -> validate is written once for composition (compose.to_dict, typed,
    checked) and once for a change (resolved.edit): any other function that puts a config in
    normal form, or resolves and validates one, is a second route that can drift from them."""
    import ast
    from pathlib import Path

    import lbexp
    allowed_normal = {("config/compose.py", "to_dict"), ("config/resolved.py", "edit")}
    # resolve then validate: composition, a change, and audit's check of a stored config (read as
    # stored: no normal form, no change)
    allowed_both = {("config/compose.py", "compose"), ("config/resolved.py", "edit"),
                    ("config/sweep.py", "expand"),              # composition of each grid point
                    ("execution/audit.py", "_config")}
    found = []
    root = Path(lbexp.__file__).parent
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        for fn in ast.walk(ast.parse(path.read_text())):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            calls = _calls(fn)
            if "normal_form" in calls and (rel, fn.name) not in allowed_normal:
                found.append(f"{rel}:{fn.name} calls normal_form")
            if {"validate", "check_edit"} & calls and {"resolve", "typed", "normal_form", "composed"} & calls \
                    and (rel, fn.name) not in allowed_both:
                found.append(f"{rel}:{fn.name} resolves and validates")
    assert not found, found
    from lbexp.config import compose as compose_module
    from lbexp.config import resolved
    assert not hasattr(resolved, "replace") and not hasattr(compose_module, "with_seed")


def test_every_option_directory_is_a_config_group_registered_from_the_schema():
    """schema.register derives its groups from fields(Config) and conf/: each directory of options
    is a group of Config (its schema registered) or one of the selectors that set keys across
    groups; Options' runner defaults are RunnerConfig's."""
    import os

    from lbexp.config import conf_dir
    from lbexp.execution.runner import FROM_RUNNER, Options
    dirs = {d for d in os.listdir(conf_dir()) if os.path.isdir(os.path.join(conf_dir(), d)) and not d.startswith("_")}
    groups = {g for g, _ in schema.option_groups(conf_dir())}
    assert dirs - groups == {"variant", "experiment", "shape", "departure", "factorial"}, dirs - groups
    assert all(schema.group_of(f) is not None for f in dataclasses.fields(schema.Config) if f.name in groups)
    assert all(getattr(Options(), k) == getattr(schema.RunnerConfig(), k) for k in FROM_RUNNER)


@pytest.mark.parametrize("over", [["seed=7"], ["variant=dnn", "seed=12", "horizon=3"], ["experiment=fair_table1"],
                                  ["seed=3", "network.width=4", "dropout.keep=2"]])
def test_a_remembered_composition_is_hydras_own(over):
    """compose remembers compositions and sets a plain seed afterwards: the config, and its run id,
    are those of Hydra composing every override itself."""
    from lbexp.config import compose as compose_module
    from lbexp.config.compose import compose_raw, hydra_context, typed
    with hydra_context():
        direct = typed(compose_raw(over))
    first, again = compose(over), compose(over)
    assert first == again == direct and run_id(first) == run_id(direct)
    assert any(k[0] == tuple(o for o in over if not o.startswith("seed=")) for k in compose_module._COMPOSED)


def test_an_edited_config_file_composes_afresh(tmp_path):
    (tmp_path / "variant").mkdir()
    f = tmp_path / "variant" / "mine.yaml"
    f.write_text("# @package _global_\nhorizon: 3.0\nvariant: mine\n")
    assert compose(["variant=mine"], config_dir=str(tmp_path)).horizon == 3.0
    import os
    f.write_text("# @package _global_\nhorizon: 4.0\nvariant: mine\n")
    st = f.stat()
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))      # a later mtime, whatever the clock's grain
    assert compose(["variant=mine"], config_dir=str(tmp_path)).horizon == 4.0
    with pytest.raises(UserError, match="seed"):
        compose(["seed=abc"])                                  # not a plain seed: Hydra's and validation's
