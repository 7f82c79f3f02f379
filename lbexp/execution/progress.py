"""A sweep's tally (what was done, skipped, failed) and its progress display."""

import math
import sys
import time
from dataclasses import MISSING, dataclass, field, fields
from types import MappingProxyType
from typing import Mapping


@dataclass(frozen=True)
class Tally:
    """What a sweep did: runner.sweep returns it, frozen (Counts is the running one)."""
    total: int = 0
    done: int = 0
    skipped: int = 0
    diverged: int = 0
    failed: int = 0
    busy: int = 0        # being run, or stored meanwhile, by another sweep on the same store
    started: float = 0.0
    failures: tuple = ()
    refused: tuple = ()     # (run_id, message): an input file changed; not stored
    run_ids: tuple = ()     # of every config, in grid order
    rows: Mapping = field(default_factory=lambda: MappingProxyType({}))   # run_id -> status, metrics of each stored

    def results(self, store, columns=None):
        """run_id -> {status, metric: value} of every run of the grid that is stored: what this sweep
        made, and for the runs it skipped as stored already, their summary rows (`columns` of them,
        else status and every metric the part holds), read from `store` only for those."""
        out = {rid: self.rows[rid] for rid in self.run_ids if rid in self.rows}
        missing = [rid for rid in dict.fromkeys(self.run_ids) if rid not in out]
        if missing:
            from ..record.columns import METRICS
            df = store.summary(columns=None if columns is None else ["run_id", *columns])
            df = df[df["run_id"].isin(missing)]
            keep = list(columns) if columns is not None else [c for c in ("status", *METRICS) if c in df.columns]
            out.update({rid: row for rid, row in zip(df["run_id"], df[keep].to_dict(orient="records"))})
        return out


class Counts:
    """A sweep's tally while it runs: counted by runner.plan and its Writer, shown by Progress;
    freeze() gives the Tally the sweep returns. Keyword arguments set counts (a test's display)."""

    def __init__(self, **counts):
        # Tally's fields, each a mutable copy of its default: one list of what a sweep counts
        for f in fields(Tally):
            v = f.default_factory() if f.default_factory is not MISSING else f.default
            setattr(self, f.name, list(v) if isinstance(v, tuple) else dict(v) if isinstance(v, Mapping) else v)
        self.started = time.perf_counter()
        self._first = None        # (time, results) when the first results were seen (eta)
        for k, v in counts.items():
            setattr(self, k, v)

    def freeze(self):
        def frozen(v):
            return tuple(v) if isinstance(v, list) else MappingProxyType(dict(v)) if isinstance(v, dict) else v
        return Tally(**{f.name: frozen(getattr(self, f.name)) for f in fields(Tally)})

    def eta(self, n, todo, now):
        """Seconds left, or NaN while estimating: the rate is taken from the first results seen on, so
        that the one-time compilation before them (a minute on a cold cache, against a fraction of a
        second a run) does not count as the runs' pace."""
        if n and self._first is None:
            self._first = (now, n)
        if self._first is None or n <= self._first[1]:
            return math.nan
        t1, n1 = self._first
        return (now - t1) / (n - n1) * (todo - n)

    def line(self):
        n = self.done + self.diverged + self.failed
        todo = self.total - self.skipped - self.busy
        eta = self.eta(n, todo, time.perf_counter())
        eta_s = "estimating" if math.isnan(eta) else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        return (f"[{n + self.skipped + self.busy}/{self.total}] done {self.done}  skipped {self.skipped + self.busy}  "
                f"diverged {self.diverged}  failed {self.failed}  ETA {eta_s}")


class Progress:
    """The sweep's progress: on a terminal a rich progress bar with the tally and the ETA, redrawn in
    place; elsewhere (a log file, CI) the tally as one line every 5 s and at the end."""

    def __init__(self, tally, stream=None, quiet=False):
        # tally: the sweep's Counts, read at each update
        self.t, self.stream, self.quiet = tally, stream or sys.stderr, quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last, self.bar = 0.0, None

    def _start(self):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
        from rich.progress import Progress as Bar
        self.bar = Bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       TextColumn("ETA"), TimeRemainingColumn(), console=Console(file=self.stream, force_terminal=True),
                       auto_refresh=False)
        self.task = self.bar.add_task("", total=self.t.total)
        self.bar.start()

    def update(self, final=False):
        if self.quiet:
            return
        t = self.t
        if self.tty:
            if self.bar is None:
                self._start()
            # runs skipped as stored count as progress, but not into the rate the ETA is taken from
            self.bar.update(self.task, completed=t.done + t.diverged + t.failed + t.skipped + t.busy,
                            description=f"done {t.done}  skipped {t.skipped + t.busy}  diverged {t.diverged}  "
                                        f"failed {t.failed}", refresh=True)
            if final:
                self.bar.stop()
            return
        now = time.perf_counter()
        if final or now - self.last > 5.0:
            self.stream.write(t.line() + "\n")
            self.last = now
