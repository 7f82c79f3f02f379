"""User errors: one line, naming the key, turned into a non-zero exit at the CLI boundary only."""


class UserError(Exception):
    """Something the user can fix (a config value, an override, a store path, a file)."""

    def __init__(self, message, key=None):
        self.key = key
        super().__init__(f"{key}: {message}" if key else message)


def first_line(exc):
    """'Type: the first line of its message' (the type alone for an empty one): an exception that
    is not ours, shown on one line."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


class InputChanged(UserError):
    """A file the config names is no longer the one its run_id was computed from."""

    def __init__(self, key):
        super().__init__("changed on disk after the run was composed (its run_id names the earlier content); "
                         "run the command again", key)
