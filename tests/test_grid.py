"""Sweep expansion: Hydra's grammar, an experiment's grid with seeds applied after composition, each
job the composition of its overrides, the ablation experiments' grids, the refusals before anything runs."""

import pytest

from lbexp.cli import app
from lbexp.config.compose import compose
from lbexp.config.sweep import expand
from tests.helpers import RUNNER, TINY


@pytest.mark.parametrize("expr, expected", [
    (["seed=1,2", "dropout.keep=3,4"], [["dropout.keep=3", "seed=1"], ["dropout.keep=4", "seed=1"],
                                        ["dropout.keep=3", "seed=2"], ["dropout.keep=4", "seed=2"]]),
    (["seed=range(0,3)"], [["seed=0"], ["seed=1"], ["seed=2"]]),
    (["seed=range(1,8,3)"], [["seed=1"], ["seed=4"], ["seed=7"]]),
    (["network.width=choice(8,12)"], [["network.width=8"], ["network.width=12"]]),
    (["solver=glob(*)"], [["solver=euler"], ["solver=rk4"]]),
    (["projection=glob(b*)"], [["projection=ball"]]),
])
def test_grammar(expr, expected):
    jobs = expand(TINY + expr)
    got = [sorted(o for o in ov if o.split("=")[0] in {e.split("=")[0] for e in expr}) for _, ov in jobs]
    assert sorted(got) == sorted(sorted(e) for e in expected)


def test_experiment_grid_and_seed_applied_after_composition():
    jobs = expand(["horizon=0.2", "solver.dt=1e-3", "experiment=paper_table1", "seed=range(0,2)"])
    assert len(jobs) == 18                # nine rows x two seeds
    assert sorted({c.variant for c, _ in jobs}) == sorted(
        ["dnn", "control", "dropout", "period_0.2", "period_0.05", "no_deactivation", "deactivation_1s", "frozen",
         "feedback"])
    assert {c.study for c, _ in jobs} == {"paper_table1"}
    dnn = [c for c, _ in jobs if c.variant == "dnn"]
    assert dnn[0].dropout.period is None and dnn[0].gains.gamma == (100.0,)


@pytest.mark.parametrize("overrides", [["seed=range(0,3)", "horizon=2"], ["horizon=2", "seed=0,2", "dropout.keep=3"],
                                       ["dropout.keep=3,4", "seed=range(0,2)"]])
def test_each_job_is_the_composition_of_its_overrides(overrides):
    # a sweep over seeds alone reuses the grid's own composition: it must be the same config
    for cfg, ov in expand(overrides):
        assert cfg == compose(ov)


def test_a_misspelt_variant_in_a_sweep_fails_before_anything_runs(tmp_path):
    # variant and experiment are optional groups: Hydra alone would run the default config for it
    store = tmp_path / "runs"
    r = RUNNER.invoke(app, ["run", "-m", "horizon=0.05", "solver.dt=1e-3", "variant=dnn,dropout,controll", "seed=range(0,2)",
                       "--store", str(store)])
    assert r.exit_code == 2 and r.output.startswith("error: variant: no option 'controll' (allowed: arm_dnn,") and " control," in r.output, r.output
    assert not store.exists()


@pytest.mark.parametrize("name, key, values, variants", [
    ("ablate_keep", ("dropout", "keep"), list(range(1, 11)), {"dropout"}),
    ("ablate_period", ("dropout", "period"), [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0], {"dropout"}),
    ("ablate_window", ("dropout", "until"), [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, float("inf")], {"dropout"}),
    ("ablate_init", ("network", "init_std"), [0.1, 0.316, 1.0, 10 ** 0.5, 10.0], {"dnn", "dropout"}),
    ("ablate_solver", ("solver", "dt"), [0.01, 0.005, 0.002, 0.001, 0.0005, 0.0002, 0.0001], {"dnn", "dropout"}),
])
def test_ablation_experiments_expand_to_their_grids(name, key, values, variants):
    jobs = [c for c, _ in expand([f"experiment={name}", "seed=range(0,3)"])]
    methods = {c.solver.method for c in jobs}
    assert len(jobs) == 3 * len(values) * len(variants) * (2 if name == "ablate_solver" else 1)
    assert {c.study for c in jobs} == {name} and {c.variant for c in jobs} == variants
    assert sorted({getattr(getattr(c, key[0]), key[1]) for c in jobs}) == sorted(values)
    assert methods == ({"euler", "rk4"} if name == "ablate_solver" else {"rk4"})
    assert {c.seed for c in jobs} == {0, 1, 2}


def test_a_zero_range_step_is_one_line_naming_the_key(tmp_path):
    # issue 24: range(0,10,0) was a ValueError traceback
    r = RUNNER.invoke(app, ["run", "-m", "horizon=0.01", "seed=range(0,10,0)", "--store", str(tmp_path / "s")])
    assert r.exit_code == 2 and r.output.startswith("error: seed: bad sweep expression"), r.output
    assert r.output.count("\n") == 1 and not (tmp_path / "s").exists()
