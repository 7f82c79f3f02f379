"""How a sweep batches seeds: one grid point's seeds in the lanes of one batch, configs without a
batched path alone, the single-seed bits stored and resumed seed by seed."""

import pytest

from lbexp.cli import app
from lbexp.config.compose import compose
from lbexp.store import Store
from tests.exact import assert_same_results
from tests.helpers import RUNNER, TINY


@pytest.mark.parametrize("overrides", [
    ["deviation.dphi_point=true"], ["network.arch=resnet", "network.blocks=2"], ["deviation.grad_transposed=true"],
    ["projection=sigma"], ["plant=two_link", "gains.alpha=5"], ["solver.backend=reference"],
    ["experiment=composite_main"]])
def test_a_config_without_a_batched_path_runs_in_batches_of_one_whatever_solver_batch(overrides):
    """issue 46: which configurations may batch (sigma-modification among them) survived planted bugs:
    each one that has a single-seed loop only is asked for one lane, even at solver.batch=8."""
    from lbexp.config.validate import validate
    from lbexp.execution.simulate import lanes
    cfg = compose(overrides + ["solver.batch=8"])
    validate(cfg)
    assert lanes(cfg) == 1
    assert lanes(compose(["solver.batch=8"])) == 8       # the paper's config batches as asked


def test_batched_sweeps_store_the_single_seed_bits_and_resume_seed_by_seed(tmp_path):
    """Seeds of one grid point run in batches of solver.batch lanes, the leftovers in a part-filled
    one (no single-seed loop to compile); a resumed sweep batches only the seeds not yet stored.
    Every run is the single-seed run."""
    from lbexp.core.compiled import target
    one = tmp_path / "one"
    assert RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,10)", "solver.batch=1", "runner.executor=serial",
                          "--store", str(one), "-q"]).exit_code == 0
    lanes = tmp_path / "lanes"
    assert RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,3)", "solver.batch=4", "--store", str(lanes),
                          "-q"]).exit_code == 0
    first = Store(lanes).summary()
    assert sorted(first["batch"]) == [3, 3, 3]          # 3 seeds: a batch of 4 lanes, one idle
    assert RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,10)", "solver.batch=4", "--store", str(lanes),
                          "-q"]).exit_code == 0
    df = Store(lanes).summary()
    assert len(df) == 10 and sorted(df["batch"]) == [3] * 6 + [4] * 4   # 7 new: batches of 4 and 3
    assert_same_results(one, lanes)
    assert set(Store(one).summary()["run_id"]) == set(df["run_id"])    # solver.batch is not hashed
    assert target.host_lanes() in (2, 4, 8)


def test_a_batched_sweep_never_runs_the_single_seed_loop(tmp_path, monkeypatch):
    """Five seeds at 4 lanes: a batch of 4 and a part-filled one, the single-seed loop never asked for."""
    from lbexp.core.compiled import host
    monkeypatch.setattr(host, "simulate", lambda p: (_ for _ in ()).throw(AssertionError("single-seed loop")))
    r = RUNNER.invoke(app, ["run", "-m", *TINY, "seed=range(0,5)", "solver.batch=4", "runner.executor=serial",
                       "--store", str(tmp_path / "s"), "-q"])
    assert r.exit_code == 0, r.output
    assert sorted(Store(tmp_path / "s").summary()["batch"]) == [1, 4, 4, 4, 4]


def test_batches_group_the_seeds_of_a_grid_point():
    from lbexp.execution.job import Batch
    from lbexp.execution.runner import batches, jobs
    cfgs = [compose(TINY + [f"seed={s}", "solver.batch=4"]) for s in range(10)]
    cfgs += [compose(TINY + [f"seed={s}", "solver.batch=4", "gains.ke=3"]) for s in range(5)]
    cfgs += [compose(TINY + [f"seed={s}", "solver.batch=1"]) for s in range(20, 22)]
    sizes = [len(b) for b in batches(jobs(cfgs))]
    assert sizes == [4, 4, 2, 4, 1, 1, 1]          # a grid point's last seeds: one part-filled batch
    assert [isinstance(b, Batch) for b in batches(jobs(cfgs))] == [True] * 5 + [False] * 2
    for b in batches(jobs(cfgs)):
        assert len({(job.cfg.gains.ke, job.cfg.solver.batch) for job in b}) == 1
