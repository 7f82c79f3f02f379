"""The docs' generated blocks (tests/docgen.py) are what the code and conf/ give now: a group, an
option, a variant, an experiment or a module added or removed without `python -m tests.docgen`
fails here."""

import pytest

from tests import docgen


@pytest.mark.parametrize("rel", sorted(docgen.BLOCKS))
def test_every_generated_block_is_current(rel):
    text = (docgen.ROOT / rel).read_text()
    assert docgen.render(text, docgen.BLOCKS[rel]) == text, f"{rel} is stale: run python -m tests.docgen"


def test_a_stale_block_is_seen(tmp_path):
    text = (docgen.ROOT / "README.md").read_text()
    stale = text.replace("`projection` (ball, none, sigma)", "`projection` (ball, none)")
    assert stale != text and docgen.render(stale, docgen.BLOCKS["README.md"]) == text
    with pytest.raises(KeyError):
        docgen.render("no blocks here", docgen.BLOCKS["README.md"])


def test_the_lists_are_complete():
    """Spot checks against what the review found missing: projection=sigma, plant=resnet10, the
    factorial group, and report/'s factorial, resnet, outcomes, power and series."""
    readme = (docgen.ROOT / "README.md").read_text()
    assert "sigma" in readme and "resnet10" in readme
    conf = (docgen.ROOT / "docs" / "configuration.md").read_text()
    assert "`factorial` |" in conf and "`gains/code`" in conf and "| `authors_factorial` |" in conf
    arch = (docgen.ROOT / "docs" / "architecture.md").read_text()
    assert all(f"`{m}`" in arch for m in ("factorial", "resnet", "outcomes", "power", "series"))


def test_the_docs_carry_no_measured_time_of_their_own():
    """A time measured on one machine goes stale in prose: the docs (not the findings, which name
    their commit) link to benchmarks/results/ for them."""
    import re
    pattern = re.compile(r"\(\d+(\.\d+)? ?(s|ms|us|µs|min|minutes) measured\)|\babout \d+(\.\d+)? ?(s|ms|us|µs|seconds|"
                         r"minutes)\)|# every section, about")
    docs = [docgen.ROOT / "README.md", docgen.ROOT / "benchmarks" / "README.md"] + \
        [p for p in (docgen.ROOT / "docs").glob("*.md") if not p.name.startswith("findings")]
    found = [f"{p.name}:{i}" for p in docs for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not found, found
