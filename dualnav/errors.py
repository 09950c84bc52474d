"""The exceptions of dualnav: one root, a few named kinds.

Every error message says which value is wrong, what it is, and what was expected, so that
a user can fix the input without reading the source.
"""

from __future__ import annotations

import difflib

#: Largest magnitude of any number dualnav reads from a file (scenario, robot description,
#: URDF origins and velocity limits): beyond it the laws' squares and step counts overflow
#: (a length of 1e300 squared is inf), and nothing physical needs it.
MAX_MAGNITUDE = 1e12
#: Largest start value of a joint [rad or m] (``[initial]``, a description's ``[neutral]``):
#: a continuous joint's angle may exceed 2 pi, not this.
MAX_START_JOINT = 1e6


class DualnavError(Exception):
    """Root of every error raised by dualnav on purpose."""


class DualnavWarning(UserWarning):
    """A legal input that will not behave as a user likely expects (e.g. a small ``k``)."""


class InvalidParameter(DualnavError, ValueError):
    """A parameter, a scenario field or an array has a bad value, type or shape."""


class ScenarioError(InvalidParameter):
    """A scenario file is malformed: names the key, the value and what was expected."""


class FrameNotFound(DualnavError, KeyError):
    """A frame or joint name does not exist in the robot model; lists the ones that do."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.message


class RobotDescriptionError(InvalidParameter):
    """A robot description (TOML, URDF, SRDF) cannot be loaded as a dualnav robot."""


class ConstraintViolation(DualnavError):
    """A state lies outside the allowed set: a factor of a navigation function is <= 0.

    Attributes:
        factor: name of the violated factor (agent pair, obstacle or constraint).
        value: its value (<= 0).
    """

    def __init__(self, factor: str, value: float, detail: str = "") -> None:
        self.factor = factor
        self.value = float(value)
        msg = f"{factor} is violated: its value is {value:.6g}, expected > 0"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


def format_names(names: list[str] | tuple[str, ...], limit: int = 40) -> str:
    """Return ``names`` as a short comma-separated list for an error message."""
    names = list(names)
    shown = ", ".join(names[:limit])
    if len(names) > limit:
        shown += f", ... ({len(names) - limit} more)"
    return shown


def suggest(name: str, names: list[str] | tuple[str, ...], count: int = 3) -> str:
    """``" (did you mean 'x' or 'y'?)"``: up to ``count`` names close to ``name``, or ``""``."""
    close = difflib.get_close_matches(name, list(names), n=count, cutoff=0.6)
    return f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
