"""Studies built of sweeps: Optuna tuning (search.py: the search space; tune.py: the study), the
fair comparison (fair.py), the step-size convergence study (convergence.py)."""
