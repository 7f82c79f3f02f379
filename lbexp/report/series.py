"""The per-sample norms of a stored trajectory, which the figures and the run commands draw."""

import numpy as np


def trajectory_norms(tr):
    """{t, e, ferr, u, theta_norm}: the norms of a stored trajectory (a DataFrame, or the columns
    Store.trajectory_columns gives), one value per sample."""
    names = tr.columns if hasattr(tr, "columns") else tr.keys()
    n = sum(1 for c in names if c.startswith("x") and c[1:].isdigit())

    def cols(name):
        return np.column_stack([np.asarray(tr[f"{name}{i + 1}"], dtype=float) for i in range(n)])
    return {"t": np.asarray(tr["t"]), "e": np.linalg.norm(cols("e"), axis=1),
            "ferr": np.linalg.norm(cols("f") - cols("phi_hat"), axis=1), "u": np.linalg.norm(cols("u"), axis=1),
            "theta_norm": np.asarray(tr["theta_norm"])}
