"""The error classes of flexspace (the lowest layer: every other module may raise them).

``ModelError``: an input (robot, scenario or sweep file, API argument) that breaks a rule; the
message names the file, the key or argument, and the rule. ``OutputError`` (a ``ModelError``): an
output location that cannot be written (a file in the way, no permission, a path leaving the
output directory, a full disk), or a directory that holds another sweep. ``NumericalError``: a
computation that failed at a valid input (Z not positive definite, a non-finite state).
docs/errors.md lists them with the exit codes and what is kept on each failure.
"""


class ModelError(ValueError):
    """A bad input: the message names the file (or argument), the key and the rule."""


class OutputError(ModelError):
    """An output that cannot be written where asked; the message names the path."""


class NumericalError(RuntimeError):
    """A numerical failure (non-positive-definite Z, non-finite state)."""
