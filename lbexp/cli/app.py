"""The Typer app and what every command shares: the error guard, the store option, table output.

User errors (lbexp.errors.UserError) become a one-line message and exit code 2 here, and only
here; a Ctrl-C or `kill PID` during a command that computes says what was kept and exits 130.
"""

import functools
import re
import signal
from pathlib import Path
from typing import Annotated

import typer

from ..errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Reproduce, stress and extend the Lb-DDNN adaptive controller.")
report_app = typer.Typer(add_completion=False, no_args_is_help=True, help="Tables and figures from the store alone.")
app.add_typer(report_app, name="report")

StoreOpt = Annotated[Path, typer.Option("--store", help="Run store directory.")]
DEFAULT_STORE = Path("runs")
FORMATS = ("table", "csv", "json")
FormatOpt = Annotated[str, typer.Option("--format", help="table | csv | json")]


def command(group=app, name=None, interrupted=None, **kw):
    """Register a command on `group` whose body raises UserError for the user's mistakes: each
    becomes one line on stderr and exit 2. With `interrupted` (what a stop keeps), SIGTERM acts as
    Ctrl-C while it runs, and either says "interrupted: ..." and exits 130 instead of dying. The
    body's int return value is the exit code."""
    def register(fn):
        @functools.wraps(fn)
        def guarded(*args, **kwargs):
            before = signal.signal(signal.SIGTERM, signal.default_int_handler) if interrupted else None
            try:
                code = fn(*args, **kwargs)
            except UserError as exc:
                typer.echo(f"error: {exc}", err=True)
                code = 2
            except KeyboardInterrupt:
                if not interrupted:
                    raise
                typer.echo(f"interrupted: {interrupted}", err=True)
                code = 130
            finally:
                if interrupted:
                    signal.signal(signal.SIGTERM, before)
            raise typer.Exit(code or 0)
        group.command(name, **kw)(guarded)
        return fn
    return register


def open_store(path):
    """The store at `path`, which must exist (the reading commands)."""
    from ..store import Store
    st = Store(path)
    if not st.exists():
        raise UserError(f"no lbexp store at {path} (run `lbexp run` first)", "--store")
    return st


def check_format(fmt):
    """Before anything is read: a bad --format is one line, not an error after the work."""
    if fmt not in FORMATS:
        raise UserError(f"unknown value {fmt!r} (allowed: {', '.join(FORMATS)})", "--format")


# control characters (C0 but newline and tab, DEL, C1): a store's text could move the cursor, retitle
# the terminal or hide lines; what lbexp prints of a store shows them as escapes instead
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def printable(text):
    """`text` with every control character but newline and tab shown as its escape (\\x1b)."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", str(text))


def print_table(out, fmt):
    if fmt != "json":            # json.dumps escapes them itself
        out = out.map(lambda v: printable(v) if isinstance(v, str) else v)
    if fmt == "csv":
        typer.echo(out.to_csv(index=False), nl=False)
    elif fmt == "json":
        # every float as the shortest text that reads back to the same bits (pandas' to_json rounds)
        import json
        rows = out.astype(object).where(out.notna(), None).to_dict(orient="records")
        typer.echo(json.dumps(rows, default=lambda v: v.item() if hasattr(v, "item") else str(v)))
    else:
        typer.echo(out.to_string(index=False) if len(out) else "(no runs)")


def echo_lines(lines):
    for line in lines:
        typer.echo(line)


def need_optuna():
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise UserError("needs optuna, which the default install leaves out: pip install 'lbexp[tune]'",
                        "lbexp tune") from None


def parse_tags(items, key):
    """KEY=VALUE pairs: a key is a label (it names a column, tag.KEY), a value is free text."""
    from ..config.validate import check_label, check_text, escaped
    out = []
    for item in items:
        k, eq, v = item.partition("=")
        if not eq or not k.strip() or k != k.strip():
            raise UserError(f"must be KEY=VALUE, got {escaped(item[:60])!r}", key)
        check_label(key, k, "tag key")
        check_text(key, v)
        out.append((k, v))
    return out
