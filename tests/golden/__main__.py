from . import record

record()
