"""User errors: one line, naming the key, turned into a non-zero exit at the CLI boundary only."""


class UserError(Exception):
    """Something the user can fix (a config value, an override, a store path, a file)."""

    def __init__(self, message, key=None):
        self.key = key
        super().__init__(f"{key}: {message}" if key else message)
