"""One exception type for user-facing problems.

Anything the user can fix (bad file, bad value, unknown name) raises
:class:`InferactError` with a single line that names the problem and the fix.
The CLI prints it as ``error: ...`` and exits with status 2; no traceback.
"""


class InferactError(ValueError):
    """A problem with the user's input, reported as one line."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


def require(condition: bool, message: str) -> None:
    """Raise :class:`InferactError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise InferactError(message)
