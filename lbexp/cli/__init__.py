"""lbexp's command line: Typer commands that parse, call the layers below, and print.

app.py holds the app, the error guard (`command`) and what the commands share; one module per
family of commands registers them: run.py (run, converge), tune.py, store.py (ls, query, show,
tag, verify, compact, migrate), report.py (report *, diff, plot, compare, power).
"""

import importlib

import typer

from .app import app

# each family registers its commands on the app when imported; `lbexp --help` lists them in this order
for _family in ("run", "tune", "store", "report"):
    importlib.import_module(f"{__name__}.{_family}")

__all__ = ["app", "main"]


def main():
    """The console script: a usage error (a missing argument, an unknown option or command) is one
    line and exit 2, as every other user error is, not click's boxed panel."""
    import sys

    # the click that typer is built on (typer vendors its own): its usage errors' base class
    usage_error = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
    try:
        code = app(standalone_mode=False)
    except usage_error as exc:
        if exc.format_message():             # (a group called bare has printed its help already)
            where = exc.ctx.command_path if getattr(exc, "ctx", None) is not None else "lbexp"
            typer.echo(f"error: {exc.format_message()} (see: {where} --help)", err=True)
        sys.exit(2)
    except typer.Abort:                      # Ctrl-C outside a run
        code = 130
    if code == 130:
        handled_keyboard_interrupt()
    sys.exit(code if isinstance(code, int) else 0)


def handled_keyboard_interrupt():
    """Tell CPython the Ctrl-C was handled. A KeyboardInterrupt that passes through exec() of a
    string (scipy's array_api_compat runs `exec("from numpy import *")` when a run first imports
    it) sets the interpreter's _Py_UnhandledKeyboardInterrupt even though lbexp catches it later,
    and `python -m lbexp` then ends by SIGINT instead of exit 130. Where the flag cannot be
    reached (no shared libpython symbol), nothing changes."""
    try:
        import ctypes
        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
    except (ImportError, ValueError, AttributeError, OSError):
        pass
