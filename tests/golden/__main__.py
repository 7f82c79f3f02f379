import sys

from . import extend, record

# python -m tests.golden: record a new version's values; --extend: add new metrics to this version's
extend() if "--extend" in sys.argv[1:] else record()
