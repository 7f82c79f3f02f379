"""Every code path of a run, stored, in one process: `python -m tests.portable STORE`.

tests/test_portable.py runs this under several CPU kernels (OPENBLAS_CORETYPE, NPY_DISABLE_CPU_FEATURES)
and compares the stores it leaves: their summary rows (every column but timing and provenance) and
the digests of every run's files must be equal, for a run id names one result on every machine.
The cases are short, so the whole set costs seconds once the kernels are compiled.
"""

import sys

# one short run: 0.06 s at dt 1e-3, masks every 0.01 s, the projection ball tight enough to act
BASE = ["horizon=0.06", "solver.dt=1e-3", "record.interval=0.002", "dropout.period=0.01", "dropout.until=0.04",
        "gains.gamma_switch=[0.03]", "metrics.transient_end=0.03", "offtraj.points=40"]
# the shapes other tests compile too (tests/test_plants.py's SMALL for the other plants, the golden
# user plant's, the Lb-ResNet variants' own): on an empty kernel cache each new shape is a compilation
SMALL = ["network.depth=3", "network.width=6"]
USER = ["network.depth=2", "network.width=4", "dropout.keep=2"]
COMPOSED = ["horizon=0.06", "record.interval=0.01", "offtraj.points=40", "solver.dt=0.002"]
# name -> (overrides, seeds); a name is a stored study, so the comparison says which case moved
CASES = {
    "dense_random": (BASE + ["projection.margin=1.05"], (0, 1)),
    "dense_euler": (BASE + ["solver=euler", "projection.margin=1.05"], (0,)),
    "policy_authors": (BASE + ["dropout.policy=authors"], (0,)),
    "policy_keep_last": (BASE + ["dropout.policy=keep_last"], (0,)),
    "policy_file": (BASE + ["dropout.policy=file", "dropout.masks_file={masks}"], (0,)),
    "no_dropout": ([o for o in BASE if not o.startswith("dropout.")] + ["dropout=none"], (0,)),
    "sigma": (BASE + ["projection=sigma", "projection.sigma=0.5"], (0,)),
    "resnet": (COMPOSED + ["variant=resnet_res"], (0,)),
    "mono": (COMPOSED + ["variant=resnet_mono", "projection=ball", "projection.margin=1.05"], (0,)),
    "chain": (COMPOSED + ["variant=resnet_chain", "projection=sigma", "projection.sigma=0.5"], (0,)),
    "second": (BASE + SMALL + ["plant=second"], (0,)),
    "five_state": (BASE + SMALL + ["plant=five_state"], (0,)),
    "two_link": (BASE + SMALL + ["plant=two_link", "gains.alpha=5", "disturbance.uncertainty=0.2"], (0,)),
    "resnet10": (BASE + SMALL + ["plant=resnet10"], (0,)),
    "user_plant": (BASE + USER + ["plant.name=custom", "plant.target=tests.user_plants:pendulum"], (0,)),
    "noise_sine": (BASE + ["disturbance=sine", "disturbance.amplitude=0.5", "disturbance.noise_snr_db=20"], (0,)),
    "white": (BASE + ["disturbance=white", "disturbance.amplitude=0.5"], (0,)),
    "band": (BASE + ["disturbance=band", "disturbance.amplitude=0.5", "disturbance.frequency=3"], (0,)),
    # solver.batch is not hashed: each lane count gets configs of its own, or its runs would be served
    "batch_1": (BASE + ["solver.batch=1", "projection.margin=1.05", "gains.ke=4"], range(2)),
    "batch_4": (BASE + ["solver.batch=4", "projection.margin=1.05", "gains.ke=6"], range(4)),
    "batch_8": (BASE + ["solver.batch=8", "projection.margin=1.05", "gains.ke=7"], range(8)),
}
# what a row may differ in between machines: how long it took and where it ran
TIMING = ("wall_s", "started_at")


def masks_file(path, depth=7, width=10, periods=3):
    """dropout.masks_file's masks, a fixed pattern, written with fixed zip metadata: the same bytes
    (so the same digest and run id) in every process that writes it."""
    import io
    import zipfile

    import numpy as np
    masks = np.zeros((periods, depth, width))
    for q in range(periods):
        for j in range(depth):
            masks[q, j, [(q + j + i) % width for i in range(1 + (q + j) % width)]] = 1.0
    import os
    buf = io.BytesIO()
    np.lib.format.write_array(buf, masks, allow_pickle=False)
    tmp = f"{path}.{os.getpid()}"
    with zipfile.ZipFile(tmp, "w") as z:
        z.writestr(zipfile.ZipInfo("masks.npy", date_time=(1980, 1, 1, 0, 0, 0)), buf.getvalue())
    os.replace(tmp, path)        # whole, whoever reads it meanwhile
    return path


def configs(directory, names=None):
    """name -> the resolved configs of CASES (or those named), one per seed, their masks file in
    `directory` (beside the stores, not in one: a store holds only what lbexp writes; and one path
    for every store of a directory, since the path is in the stored config file, whose digest is
    compared). Composition is pure Python, the same on every CPU: done once, in the caller."""
    from pathlib import Path

    from lbexp.config.compose import compose
    from lbexp.config.resolved import edit
    Path(directory).mkdir(parents=True, exist_ok=True)
    masks = masks_file(Path(directory) / "masks.npz")
    out = {}
    for name in names or CASES:
        overrides, seeds = CASES[name]
        cfg = compose([o.format(masks=masks) for o in overrides])
        out[name] = [edit(cfg, {"seed": s, "study": name}) for s in seeds]
    return out


def fill(store_dir, cfgs_by_name):
    """Run the configs configs() gave into the store at store_dir, serially, in this process."""
    from lbexp.execution import runner
    from lbexp.store import Store
    store = Store(store_dir)
    for name, cfgs in cfgs_by_name.items():
        tally = runner.sweep(cfgs, store, runner.Options(executor="serial", quiet=True))
        if tally.failed:
            raise SystemExit(f"case {name}: {tally.failed} run(s) failed")
    return store


def results(store_dir):
    """The store's summary rows, one per run id, without the columns a machine may change
    (record.provenance's, timing, the paths of input files): {run_id: {column: value}}, NaN as the text 'nan' so that
    rows compare with ==."""
    import math

    from lbexp.record.identity import DIGESTS
    from lbexp.record.provenance import COLUMNS as PROVENANCE
    from lbexp.store import Store
    df = Store(store_dir).summary()
    # where the input files lay differs between stores; what they hold is compared (digest.<name>)
    paths = {DIGESTS["init_file"], DIGESTS["masks_file"], DIGESTS["depends"]}
    drop = [c for c in df.columns if c in PROVENANCE or c in TIMING or c in paths]
    out = {}
    for row in df.drop(columns=drop).to_dict("records"):
        out[row.pop("run_id")] = {k: ("nan" if isinstance(v, float) and math.isnan(v) else
                                      (v.hex() if isinstance(v, float) else v)) for k, v in row.items()}
    return out


if __name__ == "__main__":
    # python -m tests.portable STORE [NAME...]: compose and run; or STORE --configs PICKLE: run the
    # configs a caller composed once for every environment (tests/test_portable.py)
    import pickle
    from pathlib import Path
    if sys.argv[2:3] == ["--configs"]:
        cfgs = pickle.loads(Path(sys.argv[3]).read_bytes())
    else:
        cfgs = configs(Path(sys.argv[1]).parent, sys.argv[2:] or None)
    fill(sys.argv[1], cfgs)
