"""A run's outcome: one name for each, from the kernel's stop code to the summary's `status` column.

A StrEnum, so a member is its stored string: it compares equal to the column's values, pickles to
the parent and writes to Parquet and JSON as the plain text. Beside errors.py at the package's top,
because every layer speaks of outcomes: core produces the first three, execution the last two.
"""

import enum


class Status(enum.StrEnum):
    OK = "ok"                   # the run reached its horizon
    DIVERGED = "diverged"       # |x_i| passed solver.max_state: an outcome, counted in every verdict
    INTERRUPTED = "interrupted"   # a signal stopped it: never stored (the sweep reruns it)
    FAILED = "failed"           # it raised: stored as a failure record (config, error, traceback)
    REFUSED = "refused"         # an input file changed after composition: nothing is stored


# the kernel's stop codes (ints, so the compiled loops can set them) in code order
BY_CODE = (Status.OK, Status.DIVERGED, Status.INTERRUPTED)
# the statuses the summary table holds, and of those the outcomes a verdict counts
STORED = (Status.OK, Status.DIVERGED, Status.FAILED)
OUTCOMES = (Status.OK, Status.DIVERGED)
