"""The code is ruff-clean (its configuration is in pyproject.toml): a finding fails the suite."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    exe = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if exe is None:
        pytest.fail("ruff is not installed: pip install '.[test]'")
    out = subprocess.run([exe, "check", "--no-cache", str(ROOT)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_one_registry_of_metrics_and_the_docs_agree():
    """Every metric of record.columns.REGISTRY has a row in docs/metrics.md's summary table and every
    name there is in the registry; the paper's columns are its claims."""
    import re
    from pathlib import Path

    from lbexp.record.columns import REGISTRY, shown_in
    from lbexp.report.paper import CLAIMS
    text = Path(__file__).resolve().parents[1].joinpath("docs", "metrics.md").read_text()
    table = text.split("## Summary metrics")[1].split("\n## ")[0]
    names = set()
    for row in table.splitlines():
        if row.startswith("| `"):
            for name in re.findall(r"`([^`]+)`", row.split("|")[1]):
                if name.startswith("*_"):
                    names |= {f"{m}{name[1:]}" for m in ("e_rms", "ferr_rms", "u_rms", "u_paper")}
                else:
                    names.add(name)
    assert names == set(REGISTRY), (sorted(names - set(REGISTRY)), sorted(set(REGISTRY) - names))
    assert shown_in("paper") == tuple(m for m, _, _ in CLAIMS)
    assert all(m.definition for m in REGISTRY.values())


def test_no_private_name_is_imported_across_modules():
    """A leading underscore means "this module's own": no module of lbexp imports another's (issue 34)."""
    import ast
    found = []
    for path in (ROOT / "lbexp").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                found += [f"{path.relative_to(ROOT)}: {a.name}" for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
    assert not found, found


def test_ci_runs_the_readmes_test_command_and_nothing_else():
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    tests = next(b for b in blocks if "pytest" in b)
    ci = [line for line in (root / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.startswith("#") and not line.startswith(("set ", "cd "))]
    assert ci == [tests], (ci, tests)
    assert (root / ".ci" / "run").read_text().splitlines()[2] == "set -euo pipefail"      # a failing test fails CI
    assert blocks.index(tests) == 1          # the README's second command, after the main job


def test_the_test_level_and_power_are_written_once():
    """alpha and the planned power live in report/levels.py; every report's prose and every default
    reads them there, so a change of level cannot leave a sentence or a default behind."""
    import re
    from pathlib import Path

    import lbexp
    written = re.compile(r"p < 0\.05|alpha \(?0\.05|def .*alpha=0\.05|def .*power=0\.8|80 % power|ALPHA = |POWER = ")
    root = Path(lbexp.__file__).parent
    found = [f"{p.relative_to(root)}:{i}" for p in sorted(root.rglob("*.py")) if p.name != "levels.py"
             for i, line in enumerate(p.read_text().splitlines(), 1) if written.search(line)]
    assert not found, found
