"""Studies built of sweeps: Optuna tuning and the fair comparison (tune.py), the step-size
convergence study (convergence.py)."""
