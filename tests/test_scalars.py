"""The compiled loops' scalars are named once (compiled/scalars.py): the packing follows the names,
and the loops read no slot by a bare number."""

import re
from pathlib import Path

from lbexp.api import compose
from lbexp.core.compiled import host, scalars
from lbexp.execution.simulate import prepare

COMPILED = Path(scalars.__file__).parent


def test_every_slot_holds_the_problems_value_of_its_name():
    p = prepare(compose(["plant=two_link", "gains.alpha=1.0", "disturbance.uncertainty=0.1", "horizon=0.01",
                         "offtraj.points=0"]))
    fpar, ipar = host.params(p)
    assert len(fpar) == scalars.PRM + len(p.prm) and len(ipar) == len(scalars.IPAR)
    for i, name in enumerate(scalars.FPAR):
        assert getattr(scalars, "F_" + name.upper()) == i
    for i, name in enumerate(scalars.IPAR):
        assert getattr(scalars, "I_" + name.upper()) == i
    assert fpar[scalars.F_KE] == p.ke and fpar[scalars.F_DT] == p.dt and fpar[scalars.F_UNCERTAIN] == 1.0
    assert list(fpar[scalars.PRM:]) == list(p.prm)
    assert ipar[scalars.I_N_STEPS] == p.n_steps and ipar[scalars.I_UNTIL_STEPS] == p.until_steps


def test_the_loops_read_no_scalar_by_a_bare_index():
    for name in ("kernel.py", "batched.py"):
        text = (COMPILED / name).read_text()
        assert not re.findall(r"\b[fi]par\[\d", text), name
