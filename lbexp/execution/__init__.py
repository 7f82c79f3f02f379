"""The execution layer: one run from a config (simulate.py), a job of runs in a worker (job.py,
worker.py), and sweeps of jobs (runner.py) over executors (executors.py), with their tally and
progress (progress.py)."""
