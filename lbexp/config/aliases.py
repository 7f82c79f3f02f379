"""Config keys renamed in this release, still accepted under their old names until the next one
(CHANGELOG.md): an override `eval.points=500` is read as `offtraj.points=500`, with a one-line
note on stderr."""

import sys

RENAMED = {"eval": "offtraj"}       # old group of keys -> new
_said = set()


def _new_key(key):
    head, dot, rest = key.partition(".")
    return RENAMED[head] + dot + rest if head in RENAMED else key


def rewrite(overrides):
    """The overrides with renamed keys under their new names (prefixes + ~ kept)."""
    out = []
    for o in overrides:
        sign = o[:len(o) - len(o.lstrip("+~"))]
        key, eq, value = o[len(sign):].partition("=")
        new = _new_key(key)
        if new != key and key not in _said:
            _said.add(key)
            sys.stderr.write(f"note: {key} is now called {new}; the old name works until the next release\n")
        out.append(sign + new + eq + value)
    return out
