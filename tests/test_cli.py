"""The command line: runs, bad input, the store commands."""

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from lbexp.cli import app
from tests.exact import assert_same_results

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_single_run_end_to_end(tmp_path, short):
    store = tmp_path / "runs"
    r = invoke("run", *short, "--store", store)
    assert r.exit_code == 0, r.output
    assert "run_id" in r.output and "status  ok" in r.output
    df = pd.read_parquet(store / "summary")
    assert len(df) == 1 and df["status"][0] == "ok"
    for col in ("run_id", "seed", "dropout.period", "network.width", "e_rms", "u_paper", "lbexp_version", "git_commit"):
        assert col in df.columns
    rid = df["run_id"][0]
    traj = pd.read_parquet(store / "trajectories" / f"{rid}.parquet")
    # 0.2 s on the default grid, 0.01 s (docs/store.md)
    assert len(traj) == 21 and {"t", "x1", "e3", "phi_hat2", "theta_norm", "mask"} <= set(traj.columns)
    again = invoke("run", *short, "--store", store)
    assert again.exit_code == 0 and "already in" in again.output
    assert len(pd.read_parquet(store / "summary")) == 1


def test_same_config_same_bits(tmp_path, short):
    a, b = tmp_path / "a", tmp_path / "b"
    for s in (a, b):
        assert invoke("run", *short, "dropout.keep=3", "--store", s).exit_code == 0
    assert_same_results(a, b)


def test_print_config(short):
    r = invoke("run", *short, "network.width=20", "--cfg")
    assert r.exit_code == 0 and "width: 20" in r.output


def test_help_lists_groups():
    r = invoke("run", "--help")
    assert r.exit_code == 0
    for g in ("dropout=none|paper", "solver=euler|rk4", "projection=ball|none"):
        assert g in r.output


BAD = [
    (["dropout=bogus"], "dropout: no option 'bogus' (allowed: none, paper)"),
    (["solver=rk45"], "solver: no option 'rk45' (allowed: euler, rk4)"),
    # optional groups: Hydra would skip a missing option and run the default configuration
    (["variant=dnn_"], "variant: no option 'dnn_' (allowed: arm_dnn, arm_dropout,"),
    (["experiment=paper_table"], "experiment: no option 'paper_table' (allowed: ablate_disturbance, ablate_init,"),
    (["experiment=null"], "experiment"),
    # keys the schema lacks would enter the run_id and be read by nothing
    (["+foo=1"], "foo: not a config key"),
    (["+network.widht=3"], "network.widht: not a config key"),
    (["network.widht=3"], "widht"),
    (["network.width=abc"], "network.width"),
    (["solver.dt=-1e-3"], "solver.dt"),
    (["solver.dt=0"], "solver.dt"),
    (["solver.dt=3e-3"], "horizon"),
    (["solver.dt=2e-3", "record.interval=0.002", "dropout.period=0.005"], "dropout.period"),
    (["gains.gamma_switch=[0.0505]"], "gains.gamma_switch"),
    (["dropout.keep=11"], "dropout.keep"),
    (["dropout.keep=0"], "dropout.keep"),
    (["network.width=0"], "network.width"),
    (["horizon=0"], "horizon"),
    (["horizon=-1"], "horizon"),
    (["gains.ke=nan"], "gains.ke"),
    (["gains.gamma=[100,40]", "gains.gamma_switch=[]"], "gains.gamma_switch"),
    (["network.activation=relu"], "network.activation"),
    (["projection.theta_bar=1.0"], "projection.theta_bar"),
    (["network.init_file=/nonexistent.npz"], "network.init_file"),
    (["plant.x0=[1,2]"], "plant.x0"),
    (["seed=-1"], "seed"),
    (["solver.method=rk45"], "solver"),
    (["dropout=none", "dropout.period=0.1"], "dropout.keep"),
    # inputs that broke lbexp: a seed beyond the store's int64 column (a pyarrow traceback and orphan
    # files), hours of silent compilation or a MemoryError
    (["seed=99999999999999999999"], "seed: must be an integer from 0 to 2^63 - 1"),
    (["solver.dt=1e-12"], "solver.dt: 2e+11 steps (horizon / solver.dt) is more than runner.max_steps = 1e+08; "
                          "estimated"),
    (["network.depth=10000"], "network.depth: a run needs about"),
    (["network.width=100000"], "network.width: a run needs about"),
    (["network.depth=300", "runner.max_compile_s=600"], "network.depth: compiling the kernel for 300 hidden layers"),
    (["runner.max_steps=0"], "runner.max_steps"),
]


@pytest.mark.parametrize("overrides, key", BAD, ids=[" ".join(o) for o, _ in BAD])
def test_bad_override_is_one_line_and_writes_nothing(tmp_path, short, overrides, key):
    store = tmp_path / "runs"
    r = invoke("run", *short, *overrides, "--store", store)
    assert r.exit_code == 2, r.output
    msg = r.output.strip()
    assert msg.startswith("error: ") and "\n" not in msg and "Traceback" not in msg, msg
    assert key in msg, msg
    assert not store.exists()


def test_bad_init_files(tmp_path, short):
    import numpy as np
    wrong = tmp_path / "wrong.npz"
    np.savez(wrong, **{f"V{j}": np.zeros((3, 3)) for j in range(9)})
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    for f, what in ((wrong, "shape"), (junk, "cannot read")):
        r = invoke("run", *short, f"network.init_file={f}", "--store", tmp_path / "runs")
        assert r.exit_code == 2 and what in r.output and "network.init_file" in r.output, r.output
    assert not (tmp_path / "runs").exists()


def test_init_file_is_used(tmp_path, short):
    import numpy as np

    from lbexp.core import network
    sizes = network.layer_sizes(3, 3, 7, 10, True)
    rng = np.random.default_rng(0)
    f = tmp_path / "w.npz"
    np.savez(f, **{f"V{j}": rng.normal(0, 0.3, (sizes[j], sizes[j + 1])) for j in range(8)})
    r = invoke("run", *short, f"network.init_file={f}", "--store", tmp_path / "runs")
    assert r.exit_code == 0, r.output


def test_store_path_that_is_a_file(tmp_path, short):
    f = tmp_path / "file"
    f.write_text("x")
    r = invoke("run", *short, "--store", f)
    assert r.exit_code == 2 and "--store" in r.output and f.read_text() == "x"


def test_bad_sweeps_fail_before_running(tmp_path, short):
    store = tmp_path / "runs"
    for args in (["seed=range(0,0)"], ["network.width=range(1,3"], ["nokey=1,2"], ["seed=range(0,50)", "runner.max_jobs=10"],
                 ["seed=0,99999999999999999999"], ["seed=range(0,20)", "runner.max_sweep_steps=1000"]):
        r = invoke("run", "-m", *short, *args, "--store", store)
        assert r.exit_code == 2, (args, r.output)
        assert r.output.startswith("error: ") and r.output.count("\n") == 1, r.output
    assert not store.exists()


def test_installed_entry_point(tmp_path, short):
    exe = Path(sys.executable).with_name("lbexp")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "lbexp"]
    out = subprocess.run(cmd + ["run", *short, "--store", str(tmp_path / "runs")], capture_output=True, text=True,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "status  ok" in out.stdout


def test_a_config_file_that_is_not_yaml_is_one_line(tmp_path, short):
    (tmp_path / "conf" / "variant").mkdir(parents=True)
    bad = tmp_path / "conf" / "variant" / "bad.yaml"
    bad.write_text("defaults:\n  - override /dropout: none\nvariant: [unclosed\n")
    store = tmp_path / "runs"
    for args in (["run", *short, "variant=bad"], ["run", "-m", *short, "variant=dropout,bad"]):
        r = invoke(*args, "--config-dir", tmp_path / "conf", "--store", store)
        assert r.exit_code == 2, r.output
        assert r.output == f"error: {bad}: not valid YAML at line 4, column 1: expected ',' or ']', but got '<stream end>'\n"
    assert not store.exists()


def test_converge_with_no_seeds_is_one_line(tmp_path, short):
    r = invoke("converge", "--seeds", "0", "--store", tmp_path / "runs", *short)
    assert r.exit_code == 2 and r.output == "error: --seeds: must be >= 1, got 0\n", r.output
    assert not (tmp_path / "runs").exists()


def test_renamed_keys_and_columns_still_work_for_one_release(tmp_path, short):
    store = tmp_path / "runs"
    old = [o.replace("offtraj.points", "eval.points") for o in short]
    r = invoke("run", *old, "eval.radius=0.5", "--store", store)
    assert r.exit_code == 0 and "eval.points is now called offtraj.points" in r.output, r.output
    from lbexp.store import Store
    row = Store(store).summary().iloc[0]
    assert row["offtraj.radius"] == 0.5 and row["offtraj.points"] == 50
    ls = invoke("ls", "--store", store, "--where", "eval.radius=0.5", "--columns", "run_id,proj_active,eval.radius")
    assert ls.exit_code == 0 and "proj_active_share" in ls.output, ls.output


@pytest.mark.parametrize("args, words", [(["diff", "abc"], "Missing argument 'b'"), (["nosuch"], "No such command"),
                                         (["ls", "--nope"], "No such option: --nope"),
                                         (["ls", "--limit", "abc"], "Invalid value for '--limit'")])
def test_usage_errors_of_the_installed_command_are_one_line(tmp_path, args, words):
    exe = Path(sys.executable).with_name("lbexp")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "lbexp"]
    out = subprocess.run(cmd + args, capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 2 and out.stdout == "", out
    assert out.stderr.startswith("error: ") and out.stderr.count("\n") == 1 and words in out.stderr, out.stderr


def test_converge_records_its_command_and_takes_yes(tmp_path):
    # issue 25: it told the user to pass --yes, which it lacked, and stored an empty command
    store = tmp_path / "runs"
    tiny = ["horizon=0.02", "solver.dt=2e-3", "offtraj.points=0", "dropout=none", "metrics.transient_end=0.01",
            "record.interval=2e-3"]
    big = invoke("converge", "--seeds", "1", "--store", store, *tiny, "runner.max_steps=5")
    assert big.exit_code == 2 and "pass --yes" in big.output, big.output
    r = invoke("converge", "--seeds", "1", "--store", store, "--yes", *tiny, "runner.max_steps=5")
    assert r.exit_code == 0 and "step-size study" in r.output, r.output
    from lbexp.store import Store
    commands = set(Store(store).summary()["command"])
    assert len(commands) == 1 and commands.pop().startswith("lbexp converge horizon=0.02")


def test_every_seed_of_a_sweep_is_checked_before_any_run(tmp_path):
    # issue 31, item 5: the second seed is out of range for the authors' stream; the first must not run
    store = tmp_path / "runs"
    r = CliRunner().invoke(app, ["run", "-m", "network.init=authors", "horizon=0.05", "seed=0,4294967296",
                                 "--store", str(store), "-q"])
    assert r.exit_code == 2 and r.output.startswith("error: seed: must be below 2^32"), r.output
    assert r.output.count("\n") == 1 and not store.exists()
