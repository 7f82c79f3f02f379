"""The sweep's progress line: on a terminal, off one, and its ETA."""

import math
import sys

import pytest


def test_progress_line_on_a_terminal(monkeypatch):
    import io

    from lbexp.execution.progress import Counts, Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    s = Tty()
    monkeypatch.setattr(sys, "stderr", s)
    tally = Counts(total=3, done=1)
    p = Progress(tally)                           # the default stream: stderr
    p.update()
    tally.done = 3
    p.update(final=True)
    out = s.getvalue()
    assert "done 1" in out and "1/3" in out and "done 3" in out and "3/3" in out, out


def test_progress_off_a_terminal_is_plain_lines():
    import io

    from lbexp.execution.progress import Counts, Progress
    s = io.StringIO()
    tally = Counts(total=3, done=1)
    p = Progress(tally, stream=s)
    p.update()
    tally.done = 3
    p.update(final=True)
    lines = [line.split("ETA")[0] for line in s.getvalue().splitlines()]
    assert lines == ["[1/3] done 1  skipped 0  diverged 0  failed 0  ", "[3/3] done 3  skipped 0  diverged 0  failed 0  "]


def test_the_eta_is_estimating_until_results_after_the_first_give_a_pace():
    """A cold sweep's first results come after the one-time compilation (a minute): an ETA from them
    read 560 minutes for a 3-minute job. The pace is taken from the first results seen on."""
    from lbexp.execution.progress import Counts
    c = Counts(total=900)
    c.started = 0.0
    assert math.isnan(c.eta(0, 900, 60.0))                 # nothing yet
    assert math.isnan(c.eta(8, 900, 61.0))                 # the first batch, after 61 s of compiling
    # 8 more in the next 2 s: 0.25 s a run, 884 left
    assert c.eta(16, 900, 63.0) == pytest.approx(0.25 * 884)
    assert Counts(total=3).line().endswith("ETA estimating")
