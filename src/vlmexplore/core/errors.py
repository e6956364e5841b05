"""Errors meant for users: the CLI prints their message on one line and exits with code 2."""


class UserError(Exception):
    """Bad input or a setup problem the user can fix (no traceback is shown)."""
