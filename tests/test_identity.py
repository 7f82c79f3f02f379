"""Run ids cover every input: file contents (not paths), NUMERICS_VERSION; labels stay outside."""

import os
import sys

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from lbexp import NUMERICS_VERSION
from lbexp.cli import app
from lbexp.config.compose import compose
from lbexp.core import network
from lbexp.errors import UserError
from lbexp.execution import runner
from lbexp.record.identity import digests, run_id
from lbexp.store import Store
from tests.helpers import edit, get

R = CliRunner()


def invoke(*args):
    return R.invoke(app, [str(a) for a in args])


def _weights(path, scale, seed=0):
    sizes = network.layer_sizes(3, 3, 7, 10, True)
    rng = np.random.default_rng(seed)
    np.savez(path, **{f"V{j}": rng.normal(0, scale, (sizes[j], sizes[j + 1])) for j in range(8)})


def test_labels_and_runner_are_not_hashed_numerics_is(short):
    a = compose(short)
    b = compose(short + ["study=elsewhere", "runner.workers=1", "runner=dask"])
    b = edit(b, {"variant": "another"})
    assert run_id(a) == run_id(b)
    assert run_id(a) != run_id(a, numerics=NUMERICS_VERSION + 1)
    assert run_id(a) != run_id(compose(short + ["seed=1"]))


def test_init_file_is_hashed_by_content_not_path(tmp_path, short):
    f = tmp_path / "w.npz"
    _weights(f, 0.3)
    cfg = compose(short + [f"network.init_file={f}"])
    first = run_id(cfg)
    _weights(f, 0.5)                                  # overwritten with other weights
    assert run_id(cfg) != first
    moved = tmp_path / "elsewhere.npz"
    os.rename(f, moved)
    assert run_id(compose(short + [f"network.init_file={moved}"])) == run_id(
        edit(cfg, {"network.init_file": str(moved)}))
    _weights(moved, 0.3)
    assert run_id(compose(short + [f"network.init_file={moved}"])) == first


def test_a_rewritten_init_file_is_run_not_served_from_the_store(tmp_path, short):
    f, store = tmp_path / "w.npz", tmp_path / "runs"
    _weights(f, 0.3)
    r1 = invoke("run", *short, f"network.init_file={f}", "--store", store)
    assert r1.exit_code == 0, r1.output
    _weights(f, 0.5)
    r2 = invoke("run", *short, f"network.init_file={f}", "--store", store)
    assert r2.exit_code == 0 and "already in" not in r2.output, r2.output
    df = Store(store).summary()
    assert len(df) == 2 and df["e_rms"].nunique() == 2 and df["digest.init_file"].nunique() == 2
    # the stored theta0 norm is that of each file's weights: the file was used, not only read
    for _, row in df.iterrows():
        assert row["theta0_norm"] > 0 and len(row["digest.init_file"]) == 64


PLANT = """
import math
from numba import njit

N = 2
X0 = (1.0, -1.0)

@njit(cache=True)
def f(x, out):
    out[0] = -x[0] + x[1] ** 2
    out[1] = math.sin(x[0]) - {damping} * x[1]

@njit(cache=True)
def xd(t, out):
    out[0] = math.sin(t)
    out[1] = math.cos(2.0 * t)

@njit(cache=True)
def xd_dot(t, out):
    out[0] = math.cos(t)
    out[1] = -2.0 * math.sin(2.0 * t)
"""


@pytest.fixture
def plant_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("idplant", None)


def test_an_edited_user_plant_gets_a_new_run_id_and_runs(plant_dir, short):
    (plant_dir / "idplant.py").write_text(PLANT.format(damping=0.5))
    # the reference backend: the plant's own njit functions, without compiling a loop for each
    # version of the file (the compiled path keys its cache on the file too: test_plants.py)
    ov = short + ["plant.name=custom", "plant.target=idplant", "network.depth=2", "network.width=4",
                  "dropout.keep=2", "solver.backend=reference"]
    store = plant_dir / "runs"
    r1 = invoke("run", *ov, "--store", store)
    assert r1.exit_code == 0, r1.output
    (plant_dir / "idplant.py").write_text(PLANT.format(damping=5.0))
    r2 = invoke("run", *ov, "--store", store)          # the same process: the module must be re-imported
    assert r2.exit_code == 0 and "already in" not in r2.output, r2.output
    df = Store(store).summary()
    assert len(df) == 2 and df["digest.plant"].nunique() == 2 and df["e_rms"].nunique() == 2


def test_plant_depends_enter_the_run_id(plant_dir, short):
    (plant_dir / "idplant.py").write_text(PLANT.format(damping=0.5))
    (plant_dir / "lib").mkdir()
    (plant_dir / "lib" / "a.py").write_text("A = 1\n")
    ov = short + ["plant.name=custom", "plant.target=idplant", "network.depth=2", "network.width=4",
                  "dropout.keep=2", "plant.depends=[lib/*.py]"]
    cfg = compose(ov)
    before = run_id(cfg)
    (plant_dir / "lib" / "a.py").write_text("A = 2\n")
    assert run_id(cfg) != before
    with pytest.raises(UserError, match="plant.depends: 'nothing/\\*.py' matches no file"):
        digests(compose(ov[:-1] + ["plant.depends=[nothing/*.py]"]))
    r = invoke("run", *short, "plant.depends=[lib/a.py]", "--store", plant_dir / "runs")
    assert r.exit_code == 2 and "plant.depends: only used with plant.name=custom" in r.output, r.output


def test_a_file_changed_between_composing_and_running_is_refused_and_nothing_stored(tmp_path, short):
    f, store = tmp_path / "w.npz", Store(tmp_path / "runs")
    _weights(f, 0.3)
    cfgs = [compose(short + [f"network.init_file={f}", f"seed={s}"]) for s in (0, 1)]
    todo, tally, labels = runner.plan(store, cfgs)
    _weights(f, 0.5)                                 # changed after the run ids were computed
    tally = runner.run_jobs(store, todo, tally, runner.Options(executor="serial"), labels)
    assert len(tally.refused) == 2 and tally.done == 0
    assert all("network.init_file: changed on disk" in msg for _, msg in tally.refused)
    assert len(store.summary()) == 0 and not store.failures()
    assert not list((store.root / "trajectories").iterdir()) and not list((store.root / "claims").iterdir())


def test_the_cli_refuses_a_changed_file_with_exit_2(tmp_path, short, monkeypatch):
    f = tmp_path / "w.npz"
    _weights(f, 0.3)
    real = runner.plan

    def plan_then_edit(*args, **kw):
        out = real(*args, **kw)
        _weights(f, 0.5)
        return out
    monkeypatch.setattr(runner, "plan", plan_then_edit)
    r = invoke("run", *short, f"network.init_file={f}", "--store", tmp_path / "runs")
    assert r.exit_code == 2 and "network.init_file: changed on disk" in r.output, r.output
    assert len(Store(tmp_path / "runs").summary()) == 0


def test_studies_share_runs_and_reports_of_one_do_not_change(tmp_path, short):
    store = tmp_path / "runs"
    r = invoke("run", "-m", *short, "seed=range(0,2)", "dropout.keep=3,5", "--store", store, "-q", "--study", "alpha")
    assert r.exit_code == 0, r.output
    alpha_before = Store(store).runs().query("study == 'alpha'").reset_index(drop=True)
    r = invoke("run", "-m", *short, "seed=range(0,3)", "dropout.keep=5", "--store", store, "-q", "--study", "beta")
    assert r.exit_code == 0 and "1 ok" in r.output and "2 skipped" in r.output, r.output
    runs = Store(store).runs()
    assert len(Store(store).summary()) == 5                  # 4 + 1 new: shared runs are stored once
    beta = runs[runs["study"] == "beta"]
    assert len(beta) == 3 and set(beta["seed"]) == {0, 1, 2}
    alpha_after = runs.query("study == 'alpha'").reset_index(drop=True)
    pd.testing.assert_frame_equal(alpha_before, alpha_after, check_exact=True)
    ls = invoke("ls", "--store", store, "--study", "beta", "--format", "csv", "--columns", "run_id,study,seed")
    assert ls.exit_code == 0 and ls.output.count("beta") == 3, ls.output


def test_tags_and_notes(tmp_path, short):
    store = tmp_path / "runs"
    r = invoke("run", *short, "--store", store, "--tag", "owner=ana", "--note", "first look")
    assert r.exit_code == 0, r.output
    rid = Store(store).summary()["run_id"][0]
    assert invoke("tag", rid[:6], "owner=ben", "batch=b1", "--store", store).exit_code == 0
    runs = Store(store).runs()
    assert runs.loc[0, "tag.owner"] == "ben" and runs.loc[0, "tag.note"] == "first look" and runs.loc[0, "tag.batch"] == "b1"
    ls = invoke("ls", "--store", store, "--where", "tag.owner=ben", "--columns", "run_id,tag.owner")
    assert ls.exit_code == 0 and rid in ls.output, ls.output
    show = invoke("show", rid, "--store", store)
    assert "owner: ben" in show.output and "study: default" in show.output, show.output
    for bad in (["tag", rid, "--store", store], ["tag", "nosuchrun", "a=b", "--store", store],
                ["run", *short, "--tag", "novalue", "--store", store]):
        out = invoke(*bad)
        assert out.exit_code == 2 and out.output.startswith("error: ") and out.output.count("\n") == 1, out.output


def test_provenance_columns(tmp_path, short):
    store = tmp_path / "runs"
    assert invoke("run", *short, "--store", store).exit_code == 0
    row = Store(store).summary().iloc[0]
    for col in ("numpy", "numba", "llvmlite", "scipy", "pyarrow", "hydra_core", "omegaconf", "cpu", "cpu_target",
                "source_digest", "python", "host"):
        assert isinstance(row[col], str) and row[col], col
    assert row["vector_bits"] in (128, 256, 512)
    assert row["command"].startswith("lbexp run ") and "horizon=0.2" in row["command"]
    assert row["numerics"] == str(NUMERICS_VERSION)
    from lbexp.record import provenance
    assert row["source_digest"] == _digest_of(provenance.PACKAGE_DIR)        # names the code that ran, in both cases
    commit, describe, dirty = provenance.git_state()
    if commit:                            # lbexp runs from a git checkout (a source tree, an editable install)
        import subprocess
        head = subprocess.run(["git", "-C", str(provenance.PACKAGE_DIR), "rev-parse", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
        assert row["git_commit"] == head and len(head) == 40
        assert row["git_describe"] and row["dirty"] == row["git_describe"].endswith("-dirty")
    else:
        # an installed copy (CI installs lbexp into site-packages, outside any checkout): no git
        # state is claimed for it, and the source digest alone names the code
        assert row["git_commit"] == "" and row["git_describe"] == "" and pd.isna(row["dirty"])


def _digest_of(package_dir):
    import hashlib
    h = hashlib.sha256()
    for p in sorted(package_dir.rglob("*.py")):
        h.update(str(p.relative_to(package_dir)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:16]


def test_git_state_in_a_checkout_and_outside_one(tmp_path):
    import shutil
    import subprocess

    from lbexp.record.provenance import git_state
    (tmp_path / "copy" / "lbexp").mkdir(parents=True)
    assert git_state(tmp_path / "copy" / "lbexp") == ("", "", None)            # an installed copy
    if shutil.which("git") is None:
        pytest.skip("no git on this machine: the checkout case cannot be built")
    repo = tmp_path / "repo"
    (repo / "lbexp").mkdir(parents=True)
    (repo / "lbexp" / "a.py").write_text("A = 1\n")
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t"}
    for args in (["init", "-q"], ["add", "."], ["commit", "-qm", "x"]):
        subprocess.run(["git", "-C", str(repo), *args], check=True, env=env)
    head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert git_state(repo / "lbexp") == (head, head[:7], False)
    (repo / "lbexp" / "a.py").write_text("A = 2\n")
    commit, describe, dirty = git_state(repo / "lbexp")
    assert commit == head and describe.endswith("-dirty") and dirty is True
    (repo / "sub" / "lbexp").mkdir(parents=True)                               # inside a checkout, not its lbexp/
    assert git_state(repo / "sub" / "lbexp") == ("", "", None)


def test_verify_lists_orphans_a_crash_leaves(tmp_path, short):
    store = tmp_path / "runs"
    assert invoke("run", *short, "--store", store).exit_code == 0
    assert invoke("verify", "--store", store).exit_code == 0
    (store / "trajectories" / "deadbeefdeadbeef.parquet").write_bytes(
        next((store / "trajectories").iterdir()).read_bytes())
    (store / "configs" / "deadbeefdeadbeef.yaml").write_text("seed: 0\n")
    v = invoke("verify", "--store", store)
    assert v.exit_code == 1 and v.output.count(": orphan,") == 2 and "deadbeefdeadbeef" in v.output, v.output


def test_solver_batch_does_not_enter_the_run_id():
    from lbexp.record.identity import run_id
    ids = {run_id(compose([f"solver.batch={b}"]), {}) for b in ("auto", "1", "4", "8")}
    assert len(ids) == 1


# run ids of lbexp before the keys of identity.NEUTRAL existed (commit 616a177), as literals
LEGACY = {(): "e1b5b04d7040fc32", ("variant=dnn",): "d34a3787d9f55bd6", ("plant=five_state", "seed=3"): "8eef3909249ee5b5"}


def test_runs_stored_before_the_neutral_keys_keep_their_ids():
    """Their ids at NUMERICS_VERSION 3, the version they were stored under, and at the 1 ms recording of
    their day (the default until it moved to 0.01 s): the neutral keys leave them."""
    from lbexp.api import compose
    for over, rid in LEGACY.items():
        assert run_id(compose([*over, "record.interval=1e-3"]), numerics=3) == rid


@pytest.mark.parametrize("changed, base", [
    (["dropout.policy=keep_last"], []), (["network.init=uniform"], []), (["deviation.dphi_point=true"], []),
    (["dropout=none", "network.enabled=false"], ["dropout=none"]),
    (["network.init=uniform", "network.init_low=-1.0", "network.init_high=1.0"], ["network.init=uniform"]),
    (["variant=authors_dropout", "deviation.xd5_dot=false"], ["variant=authors_dropout"])])
def test_each_neutral_key_is_hashed_away_from_its_neutral_value(changed, base):
    from lbexp.api import compose
    assert run_id(compose(changed)) != run_id(compose(base))


# --- the run id, key by key (issue 24) --------------------------------------------------------
# Every leaf of the schema, classified: a new schema key fails test_every_schema_key_is_classified
# until it is put in one of these. HASHED_BY_VALUE: a changed value changes the id. BY_CONTENT: the
# key names a file, which enters by its digest (its path does not). NOT_HASHED: how a run is
# executed or chosen, and the labels.
HASHED_BY_VALUE = {
    "seed", "horizon", "plant.name", "plant.x0", "network.depth", "network.width", "network.activation",
    "network.bias", "network.init", "network.init_std", "network.init_low", "network.init_high", "network.enabled",
    "dropout.period", "dropout.keep", "dropout.until", "dropout.policy", "deviation.xd5_dot", "deviation.dphi_point",
    "deviation.xd1_dot_sign", "deviation.offtraj_at_state", "deviation.drift_without_minv", "gains.ke", "gains.ks",
    "network.arch", "network.blocks", "deviation.grad_transposed", "projection.sigma",
    "gains.alpha", "gains.gamma", "disturbance.kind", "disturbance.amplitude", "disturbance.start",
    "disturbance.frequency", "disturbance.noise_std", "disturbance.noise_snr_db", "disturbance.u_max",
    "disturbance.uncertainty",
    "gains.gamma_switch", "projection.kind", "projection.theta_bar", "projection.margin", "solver.method",
    "solver.dt", "solver.max_state", "solver.backend", "record.interval", "metrics.transient_end",
    "metrics.paper_dt", "offtraj.points", "offtraj.radius", "network.bias_every", "deviation.gamma_first",
    "deviation.fhat_lag", "law.kind", "law.beta0", "law.kappa0", "law.k_theta", "law.alpha2", "law.alpha3", "law.kf",
    "law.gamma_norm", "testset.points", "testset.half_width",
    "plant.target"}                               # module:prefix picks the functions; the module's file enters too
BY_CONTENT = {"network.init_file": "init_file", "dropout.masks_file": "masks_file", "plant.depends": "depends"}
ALSO_BY_CONTENT = {"plant.target": "plant"}
NOT_HASHED_LEAVES = {"study", "variant", "solver.batch"}
NOT_HASHED_GROUPS = {"runner", "tune"}


def _leaves(cls, prefix=""):
    import dataclasses
    out = {}
    for f in dataclasses.fields(cls):
        key = prefix + f.name
        sub = f.type if dataclasses.is_dataclass(f.type) else None
        if sub is None and f.default_factory is not dataclasses.MISSING and dataclasses.is_dataclass(
                f.default_factory()):
            sub = type(f.default_factory())
        out.update(_leaves(sub, key + ".") if sub else {key: f})
    return out


def _changed(value):
    """A value unlike `value` of a plausible type (run_id does not validate: any change must show)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 1.5 + 0.25
    if isinstance(value, str):
        return value + "_x"
    if isinstance(value, tuple):
        return [*value, 0.5]
    if isinstance(value, dict):
        return {**value, "a": "b"}
    return 0.75                                     # None: a number where there was none


def _set(cfg, key, value):
    return edit(cfg, {key: value})


def test_every_schema_key_is_classified():
    from lbexp.config.schema import Config
    leaves = set(_leaves(Config))
    classified = HASHED_BY_VALUE | set(BY_CONTENT) | NOT_HASHED_LEAVES
    from lbexp.record.identity import DIGESTS
    assert {**BY_CONTENT, **ALSO_BY_CONTENT} == {k: d for d, k in DIGESTS.items()}
    grouped = {k for k in leaves if k.split(".")[0] in NOT_HASHED_GROUPS}
    assert leaves - grouped == classified, ("unclassified: " + str(sorted(leaves - grouped - classified))
                                            + "; classified but gone: " + str(sorted(classified - (leaves - grouped))))
    assert grouped, "runner.* and tune.* are schema groups"


@pytest.mark.parametrize("key", sorted(HASHED_BY_VALUE))
def test_each_physics_key_changes_the_run_id(key):
    base = compose([])
    changed = _set(base, key, _changed(get(base, key)))
    assert run_id(changed, {}) != run_id(base, {}), key


@pytest.mark.parametrize("key", sorted(NOT_HASHED_LEAVES) + ["runner.workers", "tune.trials"])
def test_labels_and_how_keys_leave_the_run_id(key):
    from lbexp.config.schema import Config
    base = compose([])
    keys = [key] if key not in ("runner.workers", "tune.trials") else \
        [k for k in _leaves(Config) if k.split(".")[0] == key.split(".")[0]]
    changed = base
    for k in keys:                                     # every key of the group at once
        changed = _set(changed, k, _changed(get(base, k)))
    assert run_id(changed, {}) == run_id(base, {}), keys


@pytest.mark.parametrize("key", sorted({**BY_CONTENT, **ALSO_BY_CONTENT}))
def test_a_file_key_enters_by_its_content_not_its_path(key):
    base = compose([])
    digest = {**BY_CONTENT, **ALSO_BY_CONTENT}[key]
    if key in BY_CONTENT:
        moved = _set(base, key, ["elsewhere/*.py"] if key == "plant.depends" else "elsewhere/file")
        assert run_id(moved, {digest: "a" * 64}) == run_id(base, {digest: "a" * 64}), key
    assert run_id(base, {digest: "b" * 64}) != run_id(base, {digest: "a" * 64}), key


def test_a_sweep_over_input_files_gives_each_its_own_run_id(tmp_path):
    # the sweep reads each distinct set of input files once: dropout.masks_file was missing from what
    # told the sets apart, so two mask files in one grid got the first one's run id
    from lbexp.execution.runner import jobs
    for name, cut in (("a.npz", 10), ("b.npz", 5)):
        masks = np.ones((3, 7, 10))
        masks[:, :, cut:] = 0
        np.savez(tmp_path / name, masks=masks)
    cfgs = [compose(["dropout.policy=file", f"dropout.masks_file={tmp_path / n}"]) for n in ("a.npz", "b.npz")]
    assert [j.run_id for j in jobs(cfgs)] == [run_id(c) for c in cfgs]
    assert len({j.run_id for j in jobs(cfgs)}) == 2
