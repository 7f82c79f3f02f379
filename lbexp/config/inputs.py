"""The input files a config names, read for a run: theta_hat(0) (network.init_file) and a mask
schedule (dropout.masks_file). Each is read once; with the digest its run_id was computed from,
the bytes read must be those, else InputChanged: a run never mixes one file's id with another's
contents.

A file is bounded and typed before it is read: its size on disk against runner.max_input_mb
before a byte is read, and each array's dtype, shape and unpacked size from its .npy header
before the array is unpacked (a small compressed file can claim gigabytes).
"""

import hashlib
import io
import math
import os
import zipfile

import numpy as np

from ..core import network
from ..errors import InputChanged, UserError
from .limits import cap_bytes, check_size, too_large


def read_bytes(path, key, digest, cap):
    if not os.path.isfile(path):
        raise UserError(f"no such file: {path}", key)
    try:
        check_size(path, key, cap)
        with open(path, "rb") as fh:
            data = fh.read(cap + 1)
    except OSError as exc:
        raise UserError(f"cannot read {path} ({exc.strerror})", key) from None
    if len(data) > cap:                # grown since its size was read
        raise too_large(path, len(data), cap, key)
    if digest is not None and hashlib.sha256(data).hexdigest() != digest:
        raise InputChanged(key)
    return data


def _npz(data, path, key, names, check, cap, needs=None):
    """The arrays `names` of the .npz `data`, each first judged by its .npy header:
    check(name, dtype, shape) raises a UserError for one it refuses; none is unpacked beyond `cap`
    bytes. `needs`: what a file lacking one is told it needs (else the arrays it has)."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise UserError(f"cannot read {path} as .npz ({type(exc).__name__})", key) from None
    with zf:
        members = {n[:-4]: n for n in zf.namelist() if n.endswith(".npy")}
        out = {}
        for name in names:
            if name not in members:
                raise UserError(f"{path} lacks an array named {name} "
                                f"({needs or 'has: ' + (', '.join(sorted(members)) or 'none')})", key)
            try:
                with zf.open(members[name]) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
                    elif version == (2, 0):
                        shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
                    else:
                        raise ValueError(f"npy format {version}")
            except UserError:
                raise
            except Exception as exc:  # any unreadable member is the user's to fix
                raise UserError(f"cannot read array {name} of {path} ({type(exc).__name__}: {exc})", key) from None
            if dtype.fields is not None or dtype.subdtype is not None:
                raise UserError(f"{name} in {path} has a structured dtype {dtype}; it needs plain numbers", key)
            check(name, dtype, shape)
            unpacked = math.prod(shape) * max(dtype.itemsize, 8)     # as read, then as float64
            if unpacked > cap:
                raise too_large(f"{name} in {path}", unpacked, cap, key, "unpacks to")
            try:
                with zf.open(members[name]) as fh:
                    out[name] = np.lib.format.read_array(fh, allow_pickle=False)
            except Exception as exc:
                raise UserError(f"cannot read array {name} of {path} ({type(exc).__name__})", key) from None
        return out


def _kinds(path, key, allowed, what):
    """A check for _npz that refuses dtypes outside `allowed` (numpy kind letters)."""
    def check(name, dtype, shape):
        if dtype.kind not in allowed:
            kind = {"c": "complex", "U": "text", "S": "bytes", "O": "object", "M": "date", "m": "time"}.get(
                dtype.kind, str(dtype))
            raise UserError(f"{name} in {path} holds {kind} entries ({dtype}); {what}", key)
    return check


def load_masks_file(path, depth, width, digest=None, cap=None):
    """The masks of dropout.masks_file: an .npz with an array `masks` of 0/1, shape (P, depth, width).

    Read once; with `digest` (its sha256 when the run_id was computed) the bytes read must be those."""
    key, cap = "dropout.masks_file", cap_bytes() if cap is None else cap
    kind = _kinds(path, key, "biuf", "masks need the numbers 0 and 1")

    def check(name, dtype, shape):
        kind(name, dtype, shape)
        if len(shape) != 3 or shape[0] < 1 or tuple(shape[1:]) != (depth, width):
            raise UserError(f"masks in {path} has shape {shape}, needs (P >= 1, network.depth = {depth}, "
                            f"network.width = {width})", key)
    masks = _npz(read_bytes(path, key, digest, cap), path, key, ["masks"], check, cap)["masks"]
    if not np.isin(masks, (0, 1)).all():
        raise UserError(f"masks in {path} holds values other than 0 and 1", key)
    return masks.astype(float)


def init_names(sizes, blocks=None):
    """The arrays of a network.init_file, in theta_hat's order: V0 .. Vk for a dense network
    (blocks None); for a composed one (network.arch resnet, mono, chain) B0_V0 .. B0_Vk, then
    B1_V0 .. and so on to block blocks - 1, each block the dense layout of its layer sizes."""
    layers = [f"V{j}" for j in range(len(sizes) - 1)]
    return layers if blocks is None else [f"B{p}_{v}" for p in range(int(blocks)) for v in layers]


def init_blocks(net):
    """The blocks argument of init_names for a config's network group: None for a dense network."""
    return None if net.arch == "dense" else int(net.blocks)


def init_arrays(theta, sizes, blocks=None):
    """{name: array} of theta_hat (init_names' layout): what np.savez writes for network.init_file,
    the inverse of load_init_file."""
    theta = np.asarray(theta, dtype=float)
    P = network.n_weights(tuple(sizes))
    parts = [theta] if blocks is None else [theta[p * P:(p + 1) * P] for p in range(int(blocks))]
    arrays = [V for part in parts for V in network.unpack(part, tuple(sizes))]
    return dict(zip(init_names(sizes, blocks), arrays))


def load_init_file(path, sizes, digest=None, cap=None, blocks=None):
    """theta_hat(0) from an .npz holding V0 .. Vk with shapes (L_j, L_{j+1}); for a composed network
    (blocks, the number of blocks) B0_V0 .. B{blocks-1}_Vk, every block of layer sizes `sizes`
    (init_names).

    The file is read once; with `digest` (its sha256 when the run_id was computed) the bytes
    read must be those, else InputChanged: a run never mixes one file's id with another's weights."""
    key, cap = "network.init_file", cap_bytes() if cap is None else cap
    kind = _kinds(path, key, "biuf", "theta_hat(0) needs real numbers")

    def check(name, dtype, shape):
        kind(name, dtype, shape)
        j = int(name.rpartition("V")[2])
        want = (sizes[j], sizes[j + 1])
        if tuple(shape) != want:
            raise UserError(f"{name} in {path} has shape {shape}, the network needs {want}", key)
    names = init_names(sizes, blocks)
    arrays = _npz(read_bytes(path, key, digest, cap), path, key, names, check, cap,
                  needs=f"needs {names[0]} .. {names[-1]}")
    Vs = []
    for name in names:
        V = arrays[name].astype(float)
        if not np.all(np.isfinite(V)):
            raise UserError(f"{name} in {path} has non-finite entries", key)
        Vs.append(V)
    return network.pack(Vs)
