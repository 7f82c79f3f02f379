"""The docs' generated blocks: made from conf/ and the package, never typed by hand.

A block is the text between `<!-- generated: NAME -->` and `<!-- end: NAME -->` in README.md,
docs/ or a module (as comments: the plant dispatchers); BLOCKS names the function that makes each. tests/test_docs.py fails when a block differs
from what its function gives now; `python -m tests.docgen` rewrites every block in place.
"""

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONF, PKG = ROOT / "conf", ROOT / "lbexp"
# the groups that select keys across the others (not groups of the schema), and what each is
SELECTORS = {"variant": "a Table I row, an arm of an experiment; sets the label `variant`",
             "experiment": "a grid (`hydra.sweeper.params`) or a protocol (`tune.*`); sets the label `study`",
             "shape": "`network.depth` and `network.width` by name, applied after the experiment",
             "departure": "a rung from the composite paper's setup to its code's (experiment=composite_ladder)",
             "factorial": "the levels of the authors' factorial (experiment=authors_factorial)"}


def options(group):
    """The options of a conf/ group, in name order; a group of groups (factorial) as sub/option."""
    d = CONF / group
    return sorted(str(p.relative_to(d).with_suffix("")) for p in d.rglob("*.yaml"))


def described(path):
    """The first sentence of a conf/ file's opening comment (after `# @package`)."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        if "@package" not in line:
            lines.append(line.lstrip("#").strip())
    return first_sentence(" ".join(lines))


def first_sentence(text):
    m = re.match(r"(.+?\.)(\s|$)", text.strip())
    return (m.group(1) if m else text.strip()).replace("|", "/")


def groups_line():
    from lbexp.config import schema
    groups = [g for g, _ in schema.option_groups(str(CONF))]
    parts = [f"`{g}` ({', '.join(options(g))})" for g in groups]
    parts += [f"`{g}` ({len(options(g))} options)" for g in SELECTORS]
    return "Groups and their options (conf/; docs/configuration.md lists each): " + ", ".join(parts) + "."


def options_table():
    from lbexp.config import schema
    rows = ["| group | options |", "|---|---|"]
    rows += [f"| `{g}` | {', '.join(f'`{o}`' for o in options(g))} |" for g, _ in schema.option_groups(str(CONF))]
    rows += [f"| `{g}` | {SELECTORS[g]}: {', '.join(f'`{o}`' for o in options(g))} |" for g in SELECTORS]
    return "\n".join(rows)


def _described_table(group):
    rows = [f"| `{group}` | what it is (the first sentence of conf/{group}/OPTION.yaml) |", "|---|---|"]
    rows += [f"| `{o}` | {described(CONF / group / (o + '.yaml'))} |" for o in options(group)]
    return "\n".join(rows)


def allowed_line():
    from lbexp.config import schema
    return ("Allowed values (each field's `allowed` in lbexp/config/schema.py, which validation checks): "
            + "; ".join(f"`{k}` {', '.join(v)}" for k, v in schema.allowed().items()) + ".")


def variants_table():
    return _described_table("variant")


def experiments_table():
    return _described_table("experiment")


def modules_list():
    """Each package's modules (lbexp/PACKAGE/), by name: each says what it is in its docstring."""
    out = []
    for d in sorted(p for p in PKG.rglob("*") if p.is_dir() and (p / "__init__.py").exists()):
        mods = sorted(p.stem for p in d.glob("*.py") if p.name != "__init__.py")
        if mods:
            out.append(f"- `lbexp/{(d.relative_to(PKG).as_posix() + '/') if d != PKG else ''}`: "
                       + ", ".join(f"`{m}`" for m in mods))
    return "\n".join(out)


BLOCKS = {"README.md": {"groups": groups_line},
          "docs/configuration.md": {"options": options_table, "allowed": allowed_line, "variants": variants_table,
                                    "experiments": experiments_table},
          "docs/architecture.md": {"modules": modules_list},
          "lbexp/core/plants/__init__.py": {"dispatch": lambda: _plants().dispatch_source()}}


def _plants():
    from lbexp.core import plants
    return plants
# the end marker's whole line (a Python block's markers are comments: `# <!-- end: NAME -->`)
BLOCK = re.compile(r"(<!-- generated: (\w+) -->\n)(.*?)(^[^\n]*<!-- end: \2 -->)", re.S | re.M)


def render(text, makers):
    """`text` with each block of `makers` made afresh; KeyError for a block no maker makes."""
    seen = set()

    def one(m):
        seen.add(m.group(2))
        return m.group(1) + makers[m.group(2)]() + "\n" + m.group(4)
    out = BLOCK.sub(one, text)
    missing = set(makers) - seen
    if missing:
        raise KeyError(f"no block {sorted(missing)} in the file")
    return out


def main():
    for rel, makers in BLOCKS.items():
        path = ROOT / rel
        text = path.read_text()
        new = render(text, makers)
        if new != text:
            path.write_text(new)
            print(f"rewrote {rel}", file=sys.stderr)


if __name__ == "__main__":
    main()
