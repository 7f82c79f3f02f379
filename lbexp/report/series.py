"""The per-sample norms of a stored trajectory, which the figures and the run commands draw."""

import numpy as np


def trajectory_norms(tr):
    """{t, e, ferr, u, theta_norm}: the norms of a stored trajectory (a DataFrame, or the columns
    Store.trajectory_columns gives), one value per sample."""
    names = list(tr.columns if hasattr(tr, "columns") else tr.keys())

    def cols(name):
        # each quantity's own count of components: a second-order plant's e, f, phi_hat and u have m
        # (the two-link arm's 2), not the state's n (4)
        k = sum(1 for c in names if c.startswith(name) and c[len(name):].isdigit())
        return np.column_stack([np.asarray(tr[f"{name}{i + 1}"], dtype=float) for i in range(k)])
    return {"t": np.asarray(tr["t"]), "e": np.linalg.norm(cols("e"), axis=1),
            "ferr": np.linalg.norm(cols("f") - cols("phi_hat"), axis=1), "u": np.linalg.norm(cols("u"), axis=1),
            "theta_norm": np.asarray(tr["theta_norm"])}
