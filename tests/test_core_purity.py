"""What each layer may import: the core no I/O, config or plotting library; Hydra only in
config/hydra_adapter.py, Optuna's internals only in studies/trials.py; numba not for the commands
that only read the store; no module above its layer."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "lbexp"


def _loaded(modules, code=""):
    out = subprocess.run([sys.executable, "-c", f"import sys, {', '.join(modules)}\n{code}\n"
                          "print(','.join(sorted({m.split('.')[0] for m in sys.modules})))"],
                         capture_output=True, text=True, check=True)
    return set(out.stdout.strip().split(","))


def test_core_imports_nothing_heavy():
    core = ["lbexp.core.compiled.kernel", "lbexp.core.closed_loop", "lbexp.core.metrics", "lbexp.core.offtraj"]
    assert not _loaded(core) & {"hydra", "omegaconf", "typer", "pandas", "pyarrow", "matplotlib"}


@pytest.mark.parametrize("module", ["lbexp.store", "lbexp.report.paper", "lbexp.report.grid", "lbexp.execution.worker",
                                    "lbexp.execution.job", "lbexp.record.columns", "lbexp.execution.runner",
                                    "lbexp.store.migrate"])
def test_hydra_stays_under_config(module):
    assert not _loaded([module]) & {"hydra", "omegaconf"}, module


def test_the_cli_and_its_reading_commands_do_not_load_numba():
    # building the help text, and what ls, show, verify and the reports import
    mods = ["lbexp.cli", "lbexp.store", "lbexp.store.select", "lbexp.report.paper", "lbexp.report.grid"]
    code = "from lbexp.cli import app; from typer.main import get_command; get_command(app)"
    assert "numba" not in _loaded(mods, code)


# The layers: lbexp.LAYERS, read against the tree. 0: lbexp/__init__.py and lbexp.BOTTOM; then
# one package per layer, lowest first; last: lbexp.TOP, the entry points.
import lbexp  # noqa: E402

LAYERS = [{"lbexp"} | {f"lbexp.{m}" for m in lbexp.BOTTOM}] + [{f"lbexp.{p}"} for p in lbexp.LAYERS] \
    + [{f"lbexp.{m}" for m in lbexp.TOP}]
# the console script's entry point, lbexp.main, imports the CLI when it is called (lbexp/__init__.py)
ENTRY = {("lbexp", "lbexp.cli"), ("lbexp", "lbexp.cli.main")}


def test_the_tree_is_the_layers():
    """Every package under lbexp/ is a layer of lbexp.LAYERS (or inside one), every top-level
    module is lbexp.BOTTOM's or lbexp.TOP's, and pyproject.toml installs every package."""
    import tomllib
    packages = {p.name for p in PKG.iterdir() if (p / "__init__.py").is_file()}
    modules = {p.stem for p in PKG.glob("*.py") if p.stem != "__init__"}
    assert packages - {"cli"} == set(lbexp.LAYERS), packages ^ set(lbexp.LAYERS)
    assert modules | (packages & set(lbexp.TOP)) == set(lbexp.BOTTOM) | set(lbexp.TOP), modules
    listed = set(tomllib.loads((PKG.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    on_disk = {".".join(p.relative_to(PKG.parent).parts[:-1]) for p in PKG.rglob("__init__.py")}
    assert on_disk <= listed, sorted(on_disk - listed)


def _layer(module):
    """The layer of a module: listed itself, or inside a layer's package (lbexp.core.*); the top
    package `lbexp` stands for its own __init__ only, so a new module is in no layer until placed."""
    parts = module.split(".")
    for k in range(len(parts), 1 if len(parts) > 1 else 0, -1):
        for i, layer in enumerate(LAYERS):
            if ".".join(parts[:k]) in layer:
                return i
    raise AssertionError(f"{module} is in no layer of lbexp.LAYERS")


def _module_of(target):
    """The lbexp module an import names (`from lbexp.core import network` names lbexp.core.network,
    `from lbexp.errors import UserError` names lbexp.errors): the longest prefix that is a file."""
    parts = target.split(".")
    for k in range(len(parts), 0, -1):
        base = PKG.parent.joinpath(*parts[:k])
        if base.with_suffix(".py").is_file() or (base / "__init__.py").is_file():
            return ".".join(parts[:k])
    raise AssertionError(f"{target} names no module of lbexp")


def test_a_module_in_no_layer_fails():
    for new in ("lbexp.unlisted", "lbexp.core_extra", "lbexp.reporting"):
        with pytest.raises(AssertionError, match="in no layer"):
            _layer(new)
    assert _layer("lbexp") == 0 and _layer("lbexp.core.network") == 1
    assert _layer("lbexp.report.paper") == 1 + lbexp.LAYERS.index("report") and _layer("lbexp.cli") == len(LAYERS) - 1


def _imports(path, module):
    """Every lbexp module `path` imports, at module level or inside a function."""
    tree = ast.parse(path.read_text())
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("lbexp")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("lbexp"):
                out |= {target} | {f"{target}.{a.name}" for a in node.names}
    return out


def test_no_module_imports_one_above_it():
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        module = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        mine = _layer(module)
        for target in _imports(path, module):
            theirs = _layer(_module_of(target))
            if theirs > mine and (module, target) not in ENTRY:
                bad.append(f"{module} (layer {mine}) imports {target} (layer {theirs})")
    assert not bad, "\n".join(bad)


# The core's one kind of I/O is its compile cache: these modules write generated kernels and
# numba's cache and say so on stderr; no other module of lbexp/core opens, writes or prints.
COMPILE_CACHE = {"compiled/jitcache.py", "numba_cache.py"}
IO_CALLS = ("open(", ".write(", "write_text(", "write_bytes(", "print(", "sys.stderr", "sys.stdout", "np.save",
            "np.load(", "os.remove", "os.unlink", "mkdir(", "to_parquet", "read_text(", "read_bytes(")


def test_core_does_no_io_but_its_compile_cache():
    found = []
    for path in (PKG / "core").rglob("*.py"):
        rel = path.relative_to(PKG / "core").as_posix()
        if rel in COMPILE_CACHE:
            continue
        code = [ln.split("#")[0] for ln in path.read_text().splitlines()]
        found += [f"{rel}:{i + 1}: {ln.strip()}" for i, ln in enumerate(code) if any(c in ln for c in IO_CALLS)]
    assert not found, found


def _import_graph():
    """module -> the lbexp modules it imports, at module level or inside a function."""
    root = PKG.parent
    mods = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(root).with_suffix("").parts)
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    graph = {}
    for m, p in mods.items():
        base = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        out = set()
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                t = (base[:len(base) - node.level + 1] + (node.module.split(".") if node.module else [])) if node.level \
                    else node.module.split(".")
                out |= {".".join(t + [a.name]) if ".".join(t + [a.name]) in mods else ".".join(t) for a in node.names}
            elif isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
        graph[m] = {t for t in out if t in mods and t != m}
    return graph


def test_no_import_cycles_even_inside_functions():
    # lbexp/__init__.py is both the bottom (NUMERICS_VERSION, LAYERS) and the entry point (main()
    # imports the cli): its own imports are left out, as the layers' rule leaves them
    graph = _import_graph()
    graph["lbexp"] = set()
    color, stack, cycles = {}, [], []

    def visit(u):
        color[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if color.get(v) == 1:
                cycles.append(" -> ".join(stack[stack.index(v):] + [v]))
            elif not color.get(v):
                visit(v)
        stack.pop()
        color[u] = 2
    for m in sorted(graph):
        if not color.get(m):
            visit(m)
    assert not cycles, cycles


# the adapters: the one module that imports Hydra and OmegaConf, the one that reads Optuna's internals
HYDRA_ADAPTER, OPTUNA_ADAPTER = PKG / "config" / "hydra_adapter.py", PKG / "studies" / "trials.py"
PRIVATE_OF_LIBRARIES = {"_storage", "_trial_id", "_study_id", "_internal"}


def _library_reach(tree):
    """(imports of hydra or omegaconf, attributes of PRIVATE_OF_LIBRARIES read) in a module."""
    imports = [n.lineno for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
               and any((a.name if isinstance(n, ast.Import) else n.module or "").split(".")[0] in ("hydra", "omegaconf")
                       for a in (n.names if isinstance(n, ast.Import) else [n]))]
    private = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Attribute) and n.attr in PRIVATE_OF_LIBRARIES]
    return imports, private


def test_hydra_and_optuna_internals_each_sit_in_one_adapter():
    for path in sorted(PKG.rglob("*.py")):
        imports, private = _library_reach(ast.parse(path.read_text()))
        if path != HYDRA_ADAPTER:
            assert not imports, f"{path.relative_to(PKG)}:{imports[0]} imports Hydra (only {HYDRA_ADAPTER.name} does)"
        if path not in (HYDRA_ADAPTER, OPTUNA_ADAPTER):
            assert not private, f"{path.relative_to(PKG)}:{private[0]} reads a library's private attribute"
    # in the Optuna adapter, one function reads them
    tree = ast.parse(OPTUNA_ADAPTER.read_text())
    readers = {f.name for f in ast.walk(tree) if isinstance(f, ast.FunctionDef) and _library_reach(f)[1]}
    assert readers == {"_heartbeat_target"}, readers
    assert _library_reach(ast.parse("from hydra.core import x\nimport omegaconf\ny = s._storage"))[0] == [1, 2]
