"""`lbexp run`'s logic (cli/run.py parses and prints): compose one config or expand a grid, label
it with its study, and hand it to runner.sweep."""

from ..config.compose import compose
from ..config.resolved import edit
from ..config.sweep import expand
from ..config.validate import check_label
from . import runner
from .executors import prestart


def configs(overrides, *, study=None, multirun=False, config_dir=None, yes=False, warm=False):
    """The composed configs: one, or the grid --multirun expands (yes: beyond runner.max_jobs).
    `study` (--study) is a label given as text: set on the composed configs, never parsed by Hydra.
    warm: start the workers' fork server while the grid is composed (a sweep about to run)."""
    if study is not None:
        check_label("--study", study, "study")
    if multirun:
        if warm:
            prestart(overrides)
        cfgs = [c for c, _ in expand(overrides, config_dir, force_size=yes)]
    else:
        cfgs = [compose(overrides, config_dir)]
    return cfgs if study is None else [edit(c, {"study": study}) for c in cfgs]


def run_configs(cfgs, store, *, multirun, quiet=False, **sweep):
    """Sweep `cfgs` into `store` with `sweep` (runner.Options' fields on top of runner.*): a single
    run (not multirun) in this process, without a progress line. Returns the Tally."""
    one = {} if multirun else {"executor": "serial"}
    options = runner.Options.from_config(cfgs[0], quiet=quiet or not multirun, **one, **sweep)
    return runner.sweep(cfgs, store, options)


def config_texts(cfgs):
    """`lbexp run --cfg`: each config as the YAML the store would hold."""
    import yaml

    from ..config.resolved import plain
    return [yaml.safe_dump(plain(c), sort_keys=False) for c in cfgs]


def outcome(store, tally, multirun):
    """(lines, exit code) `lbexp run` reports of a sweep's Tally; a line is (text, to stderr)."""
    said = [(f"error: run {rid}: {err}", True) for rid, err in tally.refused]
    if not multirun:
        if tally.refused:
            return said, 2
        lines, code = _single(store, tally.run_ids[0], tally)
        return said + lines, code
    said.append((f"{tally.total} jobs: {tally.done} ok, {tally.diverged} diverged, {tally.failed} failed, "
                 f"{tally.skipped} skipped (already stored), {tally.busy} run by another sweep"
                 + (f", {len(tally.refused)} refused" if tally.refused else "") + f"; store {store.root}", False))
    said += [(f"failed {rid}: {err}", True) for rid, err in tally.failures[:10]]
    return said, 2 if tally.refused else 1 if tally.failed else 0


def _single(store, rid, tally):
    """A single run's lines: where it already was, its failure, or its metrics (the row this sweep
    just made, not read back)."""
    from ..record.columns import shown_in
    from ..status import Status
    if tally.skipped:
        if rid in store.failures():
            return [(f"run {rid}: failed earlier (lbexp show {rid}; --rerun-failed to retry)", False)], 1
        head = [(f"run {rid}: already in {store.root} (use --force to rerun)", False)]
    elif tally.failed:
        return [(f"run {rid}: failed: {tally.failures[0][1]}", True)], 1
    elif tally.busy:
        return [(f"run {rid}: run by another lbexp process (see lbexp show {rid})", False)], 0
    else:
        head = []
    row = tally.results(store)[rid]
    lines = head + [(f"run_id  {rid}\nstatus  {row['status']}"
                     + (f" at t = {row['diverged_at']:g} s" if row["status"] == Status.DIVERGED else ""), False)]
    names = shown_in("run")
    width = max(map(len, names)) + 2        # proj_active_share, 17 characters, ran into its value at 16
    return lines + [(f"{k:{width}s}{row[k]:.6g}", False) for k in names], 0
