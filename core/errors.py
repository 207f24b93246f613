"""The one exception type the CLI turns into a one-line error and a non-zero exit."""


class CanloopError(Exception):
    """A user-facing error: bad input, missing file, invalid parameter."""
