"""The input files a config names, read for a run: theta_hat(0) (network.init_file) and a mask
schedule (dropout.masks_file). Each is read once; with the digest its run_id was computed from,
the bytes read must be those, else InputChanged: a run never mixes one file's id with another's
contents."""

import hashlib
import io
import os

import numpy as np

from ..core import network
from ..errors import InputChanged, UserError


def load_masks_file(path, depth, width, digest=None):
    """The masks of dropout.masks_file: an .npz with an array `masks` of 0/1, shape (P, depth, width).

    Read once; with `digest` (its sha256 when the run_id was computed) the bytes read must be those."""
    key = "dropout.masks_file"
    data = read_bytes(path, key, digest)
    try:
        with np.load(io.BytesIO(data)) as z:
            if "masks" not in z.files:
                raise UserError(f"{path} lacks an array named masks (has: {', '.join(z.files) or 'none'})", key)
            masks = np.asarray(z["masks"])
    except UserError:
        raise
    except Exception as exc:  # any unreadable file is the user's to fix
        raise UserError(f"cannot read {path} as .npz ({type(exc).__name__})", key) from None
    if masks.ndim != 3 or masks.shape[0] < 1 or masks.shape[1:] != (depth, width):
        raise UserError(f"masks in {path} has shape {masks.shape}, needs (P >= 1, network.depth = {depth}, "
                        f"network.width = {width})", key)
    if not np.isin(masks, (0, 1)).all():
        raise UserError(f"masks in {path} holds values other than 0 and 1", key)
    return masks.astype(float)


def read_bytes(path, key, digest):
    if not os.path.isfile(path):
        raise UserError(f"no such file: {path}", key)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise UserError(f"cannot read {path} ({exc.strerror})", key) from None
    if digest is not None and hashlib.sha256(data).hexdigest() != digest:
        raise InputChanged(key)
    return data


def load_init_file(path, sizes, digest=None):
    """theta_hat(0) from an .npz holding V0 .. Vk with shapes (L_j, L_{j+1}).

    The file is read once; with `digest` (its sha256 when the run_id was computed) the bytes
    read must be those, else InputChanged: a run never mixes one file's id with another's weights."""
    key = "network.init_file"
    data = read_bytes(path, key, digest)
    try:
        with np.load(io.BytesIO(data)) as z:
            arrays = {name: z[name] for name in z.files}
    except Exception as exc:  # any unreadable file is the user's to fix
        raise UserError(f"cannot read {path} as .npz ({type(exc).__name__})", key) from None
    Vs = []
    for j in range(len(sizes) - 1):
        want = (sizes[j], sizes[j + 1])
        if f"V{j}" not in arrays:
            raise UserError(f"{path} lacks array V{j} (needs V0 .. V{len(sizes) - 2})", key)
        V = arrays[f"V{j}"]
        if V.shape != want:
            raise UserError(f"V{j} in {path} has shape {V.shape}, the network needs {want}", key)
        if not np.all(np.isfinite(V)):
            raise UserError(f"V{j} in {path} has non-finite entries", key)
        Vs.append(V)
    return network.pack(Vs)
