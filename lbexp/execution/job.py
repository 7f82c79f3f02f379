"""One job of a sweep, as a worker runs it: a Job (run_id, cfg, digests) -> record. Plain data, picklable.

A record is a record.run_record.Record: run_id, cfg, digests, provenance, status ('ok', 'diverged',
'failed', or 'refused' when an input file changed after the sweep was composed: that run is not
stored), and the result (metrics, traj, columns, the layer table) or the error and traceback.
"""

import dataclasses
import datetime
import traceback

from ..config.resolved import FrozenDict, require
from ..config.schema import Config
from ..errors import InputChanged, UserError
from ..record import provenance
from ..record.identity import DIGESTS
from ..record.identity import digests as file_digests
from ..record.run_record import Record
from ..status import Status


@dataclasses.dataclass(frozen=True)
class Job:
    """What a worker needs to compute one run (immutable; it pickles as plain data)."""
    run_id: str
    cfg: Config          # the resolved, validated config (frozen: lbexp.config.resolved)
    digests: dict        # digest name -> sha256 of the input files, as the run_id was computed

    def __post_init__(self):
        require(self.cfg, "Job")
        object.__setattr__(self, "digests", FrozenDict(self.digests))   # frozen all through, as cfg is


class Batch(list):
    """Jobs of one grid point for the batched loop, however few: a grid point's last seeds, which do
    not fill a batch, run in one with idle lanes rather than in the single-seed loop, which would
    then be compiled too (runner.batches). A plain list of one job runs alone."""


def execute(job):
    """Run one job; never raises for a run that fails: a failure is a record."""
    from .simulate import simulate
    cfg, want = job.cfg, job.digests
    rec = _record(job, _now())
    try:
        _check_inputs(cfg, want)
        res = simulate(cfg, file_digests=want)
        _check_inputs(cfg, want)       # a plant file edited while the run was computing
        return _finished(rec, res)
    except InputChanged as exc:
        return dataclasses.replace(rec, status=Status.REFUSED, error=str(exc))
    except Exception as exc:  # recorded, never lost: the sweep goes on
        return dataclasses.replace(rec, status=Status.FAILED, error=f"{type(exc).__name__}: {exc}",
                                   traceback=traceback.format_exc())


def execute_batch(batch):
    """Run jobs that differ only in their seed as one batch of lanes; [record], one per job, each
    as execute() would have made it. A batch that fails as a whole is run again job by job, so
    that the job at fault gets the failure record and the others their results."""
    if len(batch) == 1 and not isinstance(batch, Batch):
        return [execute(batch[0])]
    from .simulate import simulate_batch
    started = _now()
    recs, run = [None] * len(batch), []
    for i, job in enumerate(batch):
        cfg, want = job.cfg, job.digests
        rec = _record(job, started)
        try:
            _check_inputs(cfg, want)
        except InputChanged as exc:
            rec = dataclasses.replace(rec, status=Status.REFUSED, error=str(exc))
        else:
            run.append(i)
        recs[i] = rec
    if run:
        try:
            results = simulate_batch([batch[i].cfg for i in run], file_digests=batch[run[0]].digests)
            for i in run:
                _check_inputs(batch[i].cfg, batch[i].digests)
        except Exception:
            return [recs[i] if i not in run else execute(batch[i]) for i in range(len(batch))]
        for i, res in zip(run, results):
            recs[i] = _finished(recs[i], res)
    return recs


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _record(job, started):
    return Record(run_id=job.run_id, cfg=job.cfg, digests=job.digests,
                  provenance={**provenance.static(), "started_at": started})


def _finished(rec, res):
    return dataclasses.replace(rec, status=res.metrics["status"], metrics=res.metrics, traj=res.traj,
                               columns=res.columns, layers=res.layers, layer_columns=res.layer_columns)


def _check_inputs(cfg, want):
    try:
        have = file_digests(cfg)
    except UserError as exc:            # deleted or unreadable since
        raise InputChanged(exc.key) from None
    for name, digest in want.items():
        if have.get(name) != digest:
            raise InputChanged(DIGESTS[name])
