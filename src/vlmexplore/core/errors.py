"""Errors meant for users: the CLI prints their message on one line and exits with code 2."""


class UserError(Exception):
    """Bad input or a setup problem the user can fix (no traceback is shown)."""


class EpisodeStop(Exception):
    """Raised inside a running episode to end it with a named termination (e.g. ``vlm_error``).

    Selectors and strategies raise it; the loop lets it through and the runner records
    ``termination`` with the message, keeping everything done so far."""

    def __init__(self, termination: str, message: str = "") -> None:
        super().__init__(message or termination)
        self.termination = termination
