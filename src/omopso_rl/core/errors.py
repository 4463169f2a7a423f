"""The one exception type for user mistakes: the CLI prints it as a single line."""


class UserError(Exception):
    """Bad input from the user (unknown id, option out of range, corrupt file...)."""
