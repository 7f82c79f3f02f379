"""Input files are bounded and typed before they are read (issue 31, item 4): a file's size on
disk against runner.max_input_mb before a byte is read, each array's dtype, shape and unpacked
size from its .npy header before it is unpacked. Every refusal: exit 2, one line naming the key,
and a fresh store never created."""

import numpy as np
import pytest
from typer.testing import CliRunner

from lbexp.cli import app

R = CliRunner()
# the paper network: depth 7 (a mask per hidden layer), width 10
BASE = ["horizon=0.01", "solver.dt=1e-3", "dropout.period=0.004", "dropout.until=0.008",
        "gains.gamma_switch=[0.005]", "metrics.transient_end=0.005", "offtraj.points=0"]
SIZES = [4, 10, 10, 10, 10, 10, 10, 10, 3]        # layer_sizes(n=3, m=3, depth 7, width 10, bias): V_j (L_j, L_j+1)


def refused(tmp_path, *over, key, says):
    store = tmp_path / "runs"
    r = R.invoke(app, ["run", *BASE, *[str(o) for o in over], "--store", str(store)])
    msg = r.output.strip()
    assert r.exit_code == 2, r.output
    assert msg.startswith("error: ") and "\n" not in msg and "Traceback" not in msg, msg
    assert key in msg and says in msg, msg
    assert not store.exists()
    return msg


def sparse(tmp_path, name, size=100 * 2**30):
    p = tmp_path / name
    with open(p, "wb") as fh:
        fh.truncate(size)          # 100 GB that take no disk
    return p


@pytest.mark.parametrize("key, over", [
    ("network.init_file", []),
    ("dropout.masks_file", ["dropout.policy=file"]),
    ("plant.depends", ["plant.name=custom", "plant.target=tests.user_plants:pendulum"]),
])
def test_a_huge_input_file_is_refused_before_it_is_read(tmp_path, key, over):
    f = sparse(tmp_path, "huge.npz")
    value = f"[{f}]" if key == "plant.depends" else f
    msg = refused(tmp_path, *over, f"{key}={value}", key=key, says="more than runner.max_input_mb = 64 MB")
    assert "102400 MB" in msg and "raise runner.max_input_mb" in msg


def test_the_cap_is_a_key_and_counts_bytes(tmp_path):
    init = tmp_path / "init.npz"
    np.savez(init, **{f"V{j}": np.zeros((SIZES[j], SIZES[j + 1])) for j in range(8)})
    size = init.stat().st_size
    just_below = (size - 1) / 2**20
    refused(tmp_path, f"network.init_file={init}", f"runner.max_input_mb={just_below!r}", key="network.init_file",
            says="more than runner.max_input_mb")
    r = R.invoke(app, ["run", *BASE, f"network.init_file={init}", f"runner.max_input_mb={size / 2**20!r}",
                       "--store", str(tmp_path / "ok"), "-q"])
    assert r.exit_code == 0, r.output


def _npz_claiming(path, name, shape, dtype):
    """A compressed .npz whose array `name` claims `shape`: zeros, so the file stays small."""
    np.savez_compressed(path, **{name: np.zeros(shape, dtype)})
    return path


def test_a_small_compressed_file_claiming_a_large_array_is_refused_before_unpacking(tmp_path):
    f = _npz_claiming(tmp_path / "masks.npz", "masks", (200_000, 7, 10), np.uint8)
    assert f.stat().st_size < 2**20                   # 14 MB as uint8, 112 MB as the float64 read
    refused(tmp_path, "dropout.policy=file", f"dropout.masks_file={f}", key="dropout.masks_file",
            says="unpacks to 106.812 MB, more than runner.max_input_mb = 64 MB")


def test_the_unpacked_size_is_read_from_the_header_not_the_data(tmp_path, monkeypatch):
    """The claimed shape is judged before an array is unpacked: read_array is never called."""
    import lbexp.config.inputs as inputs
    f = _npz_claiming(tmp_path / "masks.npz", "masks", (200_000, 7, 10), np.uint8)
    called = []
    monkeypatch.setattr(inputs.np.lib.format, "read_array", lambda *a, **k: called.append(a))
    refused(tmp_path, "dropout.policy=file", f"dropout.masks_file={f}", key="dropout.masks_file", says="unpacks to")
    assert not called


@pytest.mark.parametrize("dtype, says", [
    (np.dtype([("a", "u1"), ("b", "u1")]), "structured dtype"),
    (np.dtype("U1"), "holds text entries"),
    (np.dtype("c16"), "holds complex entries (complex128); masks need the numbers 0 and 1"),
    (np.dtype("O"), "holds object entries"),
])
def test_masks_of_a_wrong_dtype_are_one_line(tmp_path, dtype, says):
    f = _npz_claiming(tmp_path / "masks.npz", "masks", (2, 7, 10), dtype)
    refused(tmp_path, "dropout.policy=file", f"dropout.masks_file={f}", key="dropout.masks_file", says=says)


@pytest.mark.parametrize("shape", [(0, 7, 10), (7, 10), (1, 7, 9)])
def test_a_masks_file_without_periods_or_of_another_shape_is_one_line(tmp_path, shape):
    """issue 46: degenerate mask files survived planted bugs: a file of no periods (P = 0) would index
    past its end in the loop; it is refused before any run, as a file of the wrong layers is."""
    f = tmp_path / "masks.npz"
    np.savez(f, masks=np.zeros(shape))
    refused(tmp_path, "dropout.policy=file", f"dropout.masks_file={f}", key="dropout.masks_file",
            says=f"has shape {shape}, needs (P >= 1, network.depth = 7, network.width = 10)")


@pytest.mark.parametrize("dtype, says", [
    (np.dtype("c16"), "holds complex entries (complex128); theta_hat(0) needs real numbers"),
    (np.dtype("U3"), "holds text entries"),
    (np.dtype([("a", "f8"), ("b", "f8")]), "structured dtype"),
    (np.dtype("O"), "holds object entries"),
])
def test_init_files_of_a_wrong_dtype_are_one_line(tmp_path, dtype, says):
    f = tmp_path / "init.npz"
    arrays = {f"V{j}": np.zeros((SIZES[j], SIZES[j + 1])) for j in range(8)}
    arrays["V3"] = np.zeros((SIZES[3], SIZES[4]), dtype)
    np.savez(f, **arrays)
    refused(tmp_path, f"network.init_file={f}", key="network.init_file", says=says)


def test_an_init_file_of_integers_is_read_as_real(tmp_path):
    f = tmp_path / "init.npz"
    np.savez(f, **{f"V{j}": np.ones((SIZES[j], SIZES[j + 1]), np.int32) for j in range(8)})
    from lbexp.config.inputs import load_init_file
    theta = load_init_file(f, SIZES)
    assert theta.dtype == np.float64 and np.array_equal(theta, np.ones(sum(a * b for a, b in zip(SIZES, SIZES[1:]))))
