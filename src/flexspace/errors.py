"""The two error classes of flexspace (the lowest layer: every other module may raise them).

``ModelError``: an input (robot, scenario or sweep file, API argument) that breaks a rule; the
message names the file, the key or argument, and the rule. ``NumericalError``: a computation
that failed at a valid input (Z not positive definite, a non-finite state).
"""


class ModelError(ValueError):
    """A robot description that breaks a rule; the message names file, key and rule."""


class NumericalError(RuntimeError):
    """A numerical failure (non-positive-definite Z, non-finite state)."""
