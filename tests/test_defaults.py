"""Every default is written once, in the schema (lbexp/config/schema.py): the YAML group files say
only what differs from it, and no module below the config writes a schema default again. Every
metric a report, study or command names is the one registry's (record/columns.py)."""

import ast
import dataclasses
import re
from pathlib import Path

import yaml

from lbexp.api import compose
from lbexp.config import schema
from lbexp.record import identity

ROOT = Path(__file__).resolve().parents[1]
GROUPS = {f.name: f.type for f in dataclasses.fields(schema.Config) if dataclasses.is_dataclass(f.type)}
LEAVES = {path: f for path, f in schema.leaves(schema.Config)}


def test_no_yaml_group_file_repeats_a_schema_default():
    repeated = []
    for group, node in GROUPS.items():
        fields = {f.name: f for f in dataclasses.fields(node)}
        for path in sorted((ROOT / "conf" / group).glob("*.yaml")):
            data = yaml.safe_load(path.read_text()) or {}
            repeated += [f"{path.relative_to(ROOT)}: {k}" for k, v in data.items()
                         if k in fields and v == schema.default_of(fields[k])]
    top = yaml.safe_load((ROOT / "conf" / "config.yaml").read_text())
    repeated += [f"conf/config.yaml: {f.name}" for f in dataclasses.fields(schema.Config)
                 if f.name in top and top[f.name] == schema.default_of(f)]
    assert not repeated, repeated


def _schema_defaults_written(tree):
    """(line, key) of each `.get("key", default)` and of each dict literal that gives two or more
    schema keys of one group their schema defaults."""
    by_name = {}
    for path, f in LEAVES.items():
        by_name.setdefault(path[-1], []).append(schema.default_of(f))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get" \
                and len(node.args) == 2 and isinstance(node.args[0], ast.Constant) and node.args[0].value in by_name:
            out.append((node.lineno, node.args[0].value))
        if isinstance(node, ast.Dict):
            hits = [k.value for k, v in zip(node.keys, node.values) if isinstance(k, ast.Constant)
                    and k.value in by_name and isinstance(v, ast.Constant) and v.value in by_name[k.value]]
            if len(hits) >= 2:
                out.append((node.lineno, ",".join(hits)))
    return out


def test_no_module_writes_a_schema_default_again():
    found = []
    for path in sorted((ROOT / "lbexp").rglob("*.py")):
        if path.name == "schema.py" or "compiled" in path.parts:
            continue
        found += [f"{path.relative_to(ROOT)}:{line}: {key}" for line, key in _schema_defaults_written(
            ast.parse(path.read_text()))]
    assert not found, found


def test_the_check_finds_what_it_looks_for():
    planted = ast.parse('d = {"kind": "none", "amplitude": 0.0, **d}\nx = net.get("enabled", True)\n')
    assert [k for _, k in _schema_defaults_written(planted)] == ["kind,amplitude", "enabled"]


def test_neutral_values_are_the_fields_defaults_and_fill_completes_an_old_config():
    assert identity.NEUTRAL == {path: schema.default_of(f) for path, f in LEAVES.items() if f.metadata.get("neutral")}
    assert identity.NOT_HASHED == ("runner", "tune") and identity.NOT_HASHED_KEYS == (("solver", "batch"),)
    assert identity.LABELS == ("study", "variant")
    from lbexp.config.resolved import plain, resolve
    cfg = compose(["seed=3"])
    old = {g: ({k: v for k, v in sub.items() if (g, k) not in identity.NEUTRAL} if isinstance(sub, dict) else sub)
           for g, sub in plain(cfg).items() if g != "deviation" and g != "disturbance"}
    assert schema.fill(old) == plain(cfg)
    assert resolve(schema.fill(old)) == cfg and identity.run_id(resolve(schema.fill(old))) == identity.run_id(cfg)


# a metric's name as the reports write it: a stem of the registry's and a suffix of its families
METRIC_LIKE = re.compile(r"^(e|ferr|u|offtraj|proj|theta|sat|learn|rhs|wall)_(rms|paper|max|final|share|moved|layers|"
                         r"evals|s|overshoot|active_share|rescaled_share|rms_transient|rms_steady|paper_transient|"
                         r"paper_steady)$")


def _metric_names(tree):
    return {(n.lineno, n.value) for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            and METRIC_LIKE.match(n.value)}


def test_every_metric_a_report_names_is_the_registrys():
    from lbexp.record.columns import REGISTRY
    unknown = []
    for pkg in ("report", "studies", "cli"):
        for path in sorted((ROOT / "lbexp" / pkg).rglob("*.py")):
            unknown += [f"{path.relative_to(ROOT)}:{line}: {name}" for line, name in _metric_names(
                ast.parse(path.read_text())) if name not in REGISTRY]
    assert not unknown, unknown
    assert _metric_names(ast.parse('x = ["e_rms", "e_rmss", "ferr_max"]')) == {(1, "e_rms"), (1, "ferr_max")}


def test_the_reports_metric_lists_come_from_the_registry():
    from lbexp.record.columns import shown_in
    from lbexp.report import factorial, fair, ladder, paper, resnet
    assert (paper.COLUMNS, paper.EXTRA, paper.PAIRED) == (shown_in("paper"), shown_in("extra"), shown_in("paired"))
    assert ladder.METRICS == fair.METRICS == factorial.METRICS == shown_in("paper") == ("e_rms", "ferr_rms", "u_paper")
    assert resnet.METRICS == shown_in("resnet")
    assert [what for _, _, what in paper.CLAIMS] == ["tracking error", "function approximation error", "control effort"]


def test_the_units_docs_configuration_lists_are_the_schemas():
    text = (ROOT / "docs" / "configuration.md").read_text()
    line = next(x for x in text.splitlines() if x.startswith("Units (each field's `unit`"))
    listed = dict(re.findall(r"`([a-z_.]+)` (\w+)", line.split(":", 1)[1]))
    assert listed == schema.units()
    assert schema.units()["solver.dt"] == "s" and schema.units()["disturbance.frequency"] == "Hz"


def test_fill_completes_missing_groups_and_keys_but_never_mends_a_corrupt_one():
    out = schema.fill({"network": {"depth": 3}, "solver": 5})
    assert out["network"]["depth"] == 3 and out["network"]["width"] == 10 and out["dropout"]["keep"] == 5
    assert out["solver"] == 5             # not a mapping: left for its reader to call corrupt


def test_the_yes_help_names_every_limit_yes_goes_past():
    """--yes's help is made from cost.YES_LIMITS; those are the runner.max_* limits a command asks
    --yes for (the input-file and Gamma caps are refusals --yes does not lift)."""
    import dataclasses

    from lbexp.config import cost
    from tests.helpers import invoke
    limits = {f.name for f in dataclasses.fields(schema.RunnerConfig) if f.name.startswith("max_")}
    assert set(cost.YES_LIMITS) == limits - {"max_input_mb", "max_gamma_mb"}
    text = "".join(open(p).read() for p in ("lbexp/config/cost.py", "lbexp/config/sweep.py"))
    for key in cost.YES_LIMITS:
        assert f"runner.{key}" in text
    for cmd in ("run", "converge", "tune"):
        out = " ".join(invoke(cmd, "--help").output.replace("│", " ").split())
        for key in cost.YES_LIMITS:
            assert f"runner.{key}" in out or (key == "max_jobs" and cmd != "run"), (cmd, key)


def test_the_allowed_values_are_the_schemas_and_the_cores_codes(tmp_path):
    """Each enumerated key's values are its schema field's `allowed` metadata, which validation and
    docs/configuration.md read; where the core numbers them (a kernel's integer code is the index),
    the core's tuple is the same, in the same order."""
    from lbexp.core import activations, composite, disturbance, dropout, integrate, resnet
    a = schema.allowed()
    assert a["network.activation"] == activations.NAMES and a["solver.method"] == integrate.METHODS
    assert a["network.arch"] == resnet.ARCHS and a["dropout.policy"] == dropout.POLICIES
    assert a["disturbance.kind"] == disturbance.KINDS and a["law.kind"] == composite.LAWS
    from tests.helpers import invoke
    # where a key is read under another's value only, with that value (law.gamma_norm: the composite law's)
    context = {"law.gamma_norm": ["variant=comp_composite", "experiment=composite_main"]}
    for key, values in a.items():
        r = invoke("run", *context.get(key, []), f"{key}=nope", "--store", tmp_path / "s")
        assert r.exit_code == 2 and f"allowed: {', '.join(values)}" in r.output and key in r.output, (key, r.output)
    assert not (tmp_path / "s").exists()
