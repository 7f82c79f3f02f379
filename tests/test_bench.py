"""The benchmarks run (issue 45, item 3): every bench.py section at a tiny size (LBEXP_BENCH_TINY=1: a few
repetitions, 2 seeds, 0.2 s runs), so that a section that crashes, or stops printing its figures, is a
failing test. `rhs` and `batch` rotted unseen (a frozen Problem's field set, the batched pass's old
signature) because no test ran them.

The sections that sweep the paper's experiment, the ladder or the factorial (table1, ladder,
factorial) and `compile` (empty caches by design) compile every network shape they meet, or take
minutes whatever the size (the ladder: 2 minutes at its tiny size): they run in the slow test.
resnet and composite sweep shapes the suite compiles anyway (tests/test_report_resnet.py,
tests/test_composite.py) and run in the default one."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks" / "bench.py"
FAST = ("rhs", "weights", "batch", "roofline", "net", "sim", "profile", "overhead", "sweep", "memory", "startup",
        "resnet", "composite")
SLOW = ("table1", "ladder", "factorial", "compile")
# a figure as the sections print them: a number and its unit
FIGURE = re.compile(r"\d+(\.\d+)? ?(us|ms|s|%|x|MiB|KiB|GFLOP/s|runs/min)\b")


def _sections():
    """The section names bench.py's SECTIONS holds, read from its text (importing it would compile)."""
    text = BENCH.read_text()
    block = text[text.index("SECTIONS = {"):text.index("\n}", text.index("SECTIONS = {"))]
    return set(re.findall(r'"(\w+)": \(bench_', block))


def _run(sections):
    env = {**os.environ, "LBEXP_BENCH_TINY": "1"}
    r = subprocess.run([sys.executable, str(BENCH), *sections], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=1800)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
    # each section's header, then at least one line of figures before the next header
    parts = re.split(r"^## (\w+):", r.stdout, flags=re.M)
    seen = {}
    for name, body in zip(parts[1::2], parts[2::2]):
        seen[name] = seen.get(name, "") + body
    for s in sections:
        assert s in seen, (s, r.stdout[-2000:])
        figures = [line for line in seen[s].splitlines() if not line.startswith("##") and FIGURE.search(line)]
        assert figures, (s, seen[s][-1500:])
    return r.stdout


def test_every_section_is_in_one_of_the_two_tests_and_in_the_help():
    assert _sections() == set(FAST) | set(SLOW)
    r = subprocess.run([sys.executable, str(BENCH), "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and all(re.search(rf"^{s}: +\S", r.stdout, re.M) for s in _sections()), r.stdout


def test_the_in_process_and_short_sweep_sections_run_and_print_their_figures():
    out = _run(FAST)
    assert out.count("(same bits: True)") == 3, out          # every batched lane its single-seed run


@pytest.mark.slow
def test_the_experiment_and_compile_sections_run_and_print_their_figures():
    _run(SLOW)
