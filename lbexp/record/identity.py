"""What a run is: its run_id, and the content digests of the files its config names.

run_id = the first 16 hex digits of sha256 over the canonical JSON of
    {numerics: NUMERICS_VERSION, config: the physics config, digests: the input files' digests}
where the physics config is everything that can change a number: not `runner.*` (how a run is
executed) and not the labels (`study`, `variant`), which the store records as membership so
that one stored run can belong to several studies. A file the config names enters by its
content (sha256 of its bytes), not its path: overwrite it and the run_id changes; move it and
the run_id stays.

The files: `network.init_file`; for a user plant (`plant.name=custom`) the file of the module
`plant.target` names; and `plant.depends`, a list of paths or globs of the plant's other
source files. No I/O beyond reading those files.
"""

import glob
import hashlib
import importlib.util
import json
import os
import sys

from .. import NUMERICS_VERSION
from ..config import schema
from ..config.limits import cap_bytes, check_size
from ..config.resolved import plain, require
from ..errors import UserError

# what the schema's metadata says (config/schema.py): how a run is executed, and how `lbexp tune`
# chooses runs (runner, tune); solver.batch (a batched run gives the single-seed bits); the labels
# (membership, recorded beside the run by store.py, never hashed)
NOT_HASHED, NOT_HASHED_KEYS = schema.unhashed()
LABELS = schema.labels()
# the files a config can name: digest (column digest.<name>) -> the config key that names it
DIGESTS = {"init_file": "network.init_file", "plant": "plant.target", "depends": "plant.depends",
           "masks_file": "dropout.masks_file"}
# Keys (and digests) added after the store's first runs at NUMERICS_VERSION 3, at the value that
# leaves the numbers as they were (the schema's neutral fields, at their defaults): at that value a
# key is left out of the hashed text, so that every run stored before it keeps its run_id; any
# other value is hashed as usual.
NEUTRAL = schema.neutral_values()
NEUTRAL_DIGESTS = ("masks_file",)
# Corrections within NUMERICS_VERSION 3 that move the numbers of some runs only (lbexp/__init__.py
# lists them): the runs a correction applies to hash its name, so they get new run ids and no run
# stored before it serves the old numbers; every other run keeps its id.
# name -> (the NUMERICS_VERSION it amends, whether it applies to a run's hashed config)
AMENDMENTS = {"feedback_offtraj": (3, lambda body: body.get("network", {}).get("enabled") is False)}


def file_sha256(path):
    """sha256 hex of a file's bytes, read in blocks of 1 MiB (never the whole file at once)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sha256_file(path, key, cap):
    """file_sha256 of an input file the config names under `key`; one larger than `cap` bytes
    (runner.max_input_mb) is refused before a byte is read."""
    try:
        check_size(path, key, cap)
        return file_sha256(path)
    except OSError as exc:
        raise UserError(f"cannot read {path} ({exc.strerror})", key) from None


def plant_file(target):
    """The source file of the module a plant.target names (found as user_plant.load imports it:
    the working directory first), without importing it."""
    from ..config.user_plant import split_target
    mod_name = split_target(target)[0]
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        spec = importlib.util.find_spec(mod_name)      # imports the packages above it: they may raise anything
    except Exception as exc:
        raise UserError(f"cannot find module {mod_name!r}: {str(exc).splitlines()[0] if str(exc) else ''} "
                        f"({type(exc).__name__})", "plant.target") from None
    if spec is None or not spec.origin or not os.path.isfile(spec.origin):
        raise UserError(f"cannot find the source file of module {mod_name!r}", "plant.target")
    return spec.origin


def depends_files(patterns):
    """The files plant.depends names, sorted; a pattern that matches no file is an error."""
    out = set()
    for pat in patterns:
        hits = [p for p in glob.glob(pat, recursive=True) if os.path.isfile(p)]
        if not hits:
            raise UserError(f"{pat!r} matches no file", "plant.depends")
        out.update(os.path.normpath(p) for p in hits)
    return sorted(out)


def files_named(cfg):
    """What decides digests(cfg): plant.name and the value of every config key DIGESTS names.
    Configs equal in it have the same digests (a sweep reads each distinct set of files once)."""
    def value(key):
        group, leaf = key.split(".")
        return getattr(getattr(cfg, group), leaf)
    return json.dumps([cfg.plant.name, *(value(k) for k in DIGESTS.values())], sort_keys=True)


def digests(cfg):
    """{name: sha256 hex or None} of the files a resolved config names (None where it names none)."""
    out = dict.fromkeys(DIGESTS)
    cap = cap_bytes(cfg)
    init_file = cfg.network.init_file
    if init_file is not None:
        out["init_file"] = sha256_file(init_file, DIGESTS["init_file"], cap)
    masks_file = cfg.dropout.masks_file
    if masks_file is not None:
        out["masks_file"] = sha256_file(masks_file, DIGESTS["masks_file"], cap)
    plant = cfg.plant
    if plant.name == "custom" and plant.target:
        out["plant"] = sha256_file(plant_file(plant.target), DIGESTS["plant"], cap)
    if plant.depends:
        h = hashlib.sha256()
        for path in depends_files(plant.depends):
            h.update(path.encode() + b"\0" + sha256_file(path, DIGESTS["depends"], cap).encode() + b"\0")
        out["depends"] = h.hexdigest()
    return out


def physics(cfg):
    """The plain dict (resolved.plain) of a resolved config less what cannot change a number:
    runner.*, solver.batch and the labels. What the store writes of a run's config."""
    return _physics(plain(cfg))


def _physics(body):
    out = {k: v for k, v in body.items() if k not in NOT_HASHED and k not in LABELS}
    for group, key in NOT_HASHED_KEYS:
        if isinstance(out.get(group), dict) and key in out[group]:
            out[group] = {k: v for k, v in out[group].items() if k != key}
    return out


def run_id(cfg, file_digests=None, numerics=NUMERICS_VERSION):
    """The run's content address: of a resolved config (schema.Config, config/resolved.py) and
    `file_digests` as digests(cfg) gives them (computed if None)."""
    require(cfg, "run_id")
    return stored_run_id(plain(cfg), digests(cfg) if file_digests is None else file_digests, numerics)


def stored_run_id(body, file_digests, numerics=NUMERICS_VERSION):
    """The run id of a config as the store holds it: a plain dict in the layout it was written
    with, hashed as it is (store/verify.py checks a stored config by it, store/migrate.py moves
    old runs). Paths of the files the digests cover (network.init_file, plant.depends,
    dropout.masks_file) are not hashed: the content is what a run reads."""
    body = _physics(body)
    body["network"] = {**body["network"], "init_file": None}
    body["plant"] = {**body["plant"], "depends": []}
    if isinstance(body.get("dropout"), dict) and "masks_file" in body["dropout"]:
        body["dropout"] = {**body["dropout"], "masks_file": None}
    for (group, key), neutral in NEUTRAL.items():
        if isinstance(body.get(group), dict) and key in body[group] and body[group][key] == neutral:
            body[group] = {k: v for k, v in body[group].items() if k != key}
    body = {k: v for k, v in body.items() if v != {}}          # a group left empty (deviation, all off)
    file_digests = {k: v for k, v in file_digests.items() if not (k in NEUTRAL_DIGESTS and v is None)}
    hashed = {"numerics": int(numerics), "config": body, "digests": file_digests}
    amended = [name for name, (version, applies) in AMENDMENTS.items() if version == int(numerics) and applies(body)]
    if amended:
        hashed["amended"] = amended
    text = json.dumps(hashed, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
