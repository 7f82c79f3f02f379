"""lbexp.api checks what it is given as the command line does: no config it runs bypasses
validation, and a wrong type is one clear TypeError (issue 46, the public API)."""

import dataclasses

import pytest

from lbexp import api
from lbexp.config.plant import plant_of
from lbexp.core import problem
from lbexp.errors import UserError

from .helpers import TINY


@pytest.mark.parametrize("x0", [(1.0,), (1.0,) * 8])
def test_an_x0_of_the_wrong_length_is_the_clis_error_not_a_run(x0):
    with pytest.raises(UserError, match=rf"plant.x0: needs 3 values for plant paper, got {len(x0)}"):
        api.edit(api.compose(TINY), {"plant.x0": list(x0)})
    # a config changed past edit (dataclasses.replace) is validated by simulate as the CLI would
    cfg = api.compose(TINY)
    bad = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, x0=x0))
    with pytest.raises(UserError, match=rf"plant.x0: needs 3 values for plant paper, got {len(x0)}"):
        api.simulate(bad)


def test_the_core_never_packs_a_state_of_another_length():
    """Below validation too: problem.build refuses an x0 that is not the plant's n values (the
    compiled loops index the state by n, so a longer one was written past its end)."""
    cfg = api.compose(TINY)
    bad = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, x0=(1.0,) * 8))
    with pytest.raises(ValueError, match="plant.x0: needs 3 values"):
        problem.build(bad, plant_of(cfg))


def test_any_value_compose_would_refuse_is_refused_by_edit_and_by_simulate():
    with pytest.raises(UserError, match="gains.ke"):
        api.edit(api.compose(TINY), {"gains.ke": -1.0})
    cfg = api.compose(TINY)
    with pytest.raises(UserError, match="gains.ke"):
        api.simulate(dataclasses.replace(cfg, gains=dataclasses.replace(cfg.gains, ke=-1.0)))


def test_a_string_of_overrides_is_a_type_error_not_read_character_by_character():
    with pytest.raises(TypeError, match=r"list of override strings, not a string: compose\(\['horizon=0.05'\]\)"):
        api.compose("horizon=0.05")


def test_a_dict_is_not_a_config():
    with pytest.raises(TypeError, match="simulate takes a resolved config"):
        api.simulate({"seed": 0, "horizon": 0.05})


def test_a_valid_config_runs_as_before():
    res = api.simulate(api.compose(TINY))
    assert res.metrics["status"] == "ok" and res.traj.shape[0] > 1


# ---- figures tolerate their own rounding (issue 46) ----------------------------------------------

def test_error_bars_are_never_negative_and_follow_the_interval():
    import numpy as np

    from lbexp.report.figures import error_bars
    got = error_bars([1.0, 2.0, 5.0, np.nan, 3.0], [0.5, 2.0 + 1e-15, 4.0, 0.0, -np.inf], [2.0, 3.0, 5.0 - 1e-15, 1.0, 4.0])
    assert np.array_equal(got, [[0.5, 0.0, 1.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0, 1.0]])


def test_the_factorial_figure_draws_an_estimate_rounding_put_outside_its_interval(tmp_path):
    """report factorial crashed on a valid store: an effect 1e-16 outside its bootstrap interval
    gave matplotlib a negative error bar, and the report stopped with its .md and .csv written."""
    from lbexp.report import factorial
    rows = []
    for part, m in [("failure", "divergence")] + [("performance", m) for m in factorial.METRICS]:
        for i, f in enumerate(factorial.FACTORS):
            est = 1.0 + i
            rows.append({"part": part, "metric": m, "order": 1, "effect": f, "estimate": est, "lo": est + 1e-16 * 8,
                         "hi": est + 2})
        for a, b in zip(factorial.FACTORS, factorial.FACTORS[1:]):
            rows.append({"part": part, "metric": m, "order": 2, "effect": f"{a} x {b}", "estimate": 0.5, "lo": 0.0,
                         "hi": 1.0})
    factorial._figure(rows, tmp_path / "factorial.png")
    assert (tmp_path / "factorial.png").stat().st_size > 0
